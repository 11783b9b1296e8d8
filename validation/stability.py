"""The stability matrix: runs every case of stability_cases.cases(quick) and classifies it.

A case is {"name", "group", "description", "scene" (JSON scene dict), "until_time", "expect"}
with expect in stable | diverged | rejected | any (and optionally "max_density_error"; a
rejected case has the "field" its error must start with). Outcomes: stable, diverged, rejected, and the
failures crash (the server died; it is restarted and the matrix goes on), hang (the case's wall
deadline passed), nan (NaN/Inf in the final frame), unstable (reached the end but the density
error passed its bound or a fluid particle is outside the domain), error (another RPC failure, or
a rejection that does not name the case's field).
After every case the server must still answer its health check.
"""
import numpy as np

from runner import run_session

# "Bounded": max (rho - rho0)/rho0 at the end, 10 x the Ma^2 ~ 1 % target; a case may set its own
# as "max_density_error".
MAX_DENSITY_ERROR = 0.1
FAILURES = ("crash", "hang", "nan", "error", "unstable")
CHUNKS = 20               # StepSession calls per case


def outside_domain(scene, x):
    """Number of fluid particles outside the domain box (periodic axes: outside [lo, hi))."""
    d = scene["dimension"]
    lo = np.array([scene["domain"]["lo"].get(a, 0.0) for a in "xyz"][:d])
    hi = np.array([scene["domain"]["hi"].get(a, 0.0) for a in "xyz"][:d])
    tol = 1e-6 * float(np.max(hi - lo))
    # Solid-particle walls (the default): a particle is through a wall once it is past the wall's
    # solid layers, which the support radius bounds (the engine's own LEFT_DOMAIN check uses the
    # outermost layer); inside the layers it is still being pushed back.
    if "reflect" not in scene.get("walls", {}):
        tol += float(scene.get("support_factor", 2.0)) * float(scene["particle_spacing"])
    periodic = np.array((list(scene.get("periodic", [])) + [False] * 3)[:d], dtype=bool)
    tol = np.where(periodic, 1e-6 * float(np.max(hi - lo)), tol)
    out = (x < lo - tol) | (x > hi + tol)
    return int(out.any(axis=1).sum())


def run_case(server, case, deadline_s):
    """One matrix row: {case, group, outcome, expected, steps, sim_time, wall_seconds, diagnosis}."""
    until = float(case["until_time"])
    r = run_session(server, case["scene"], until, until / CHUNKS, deadline_s=deadline_s)
    outcome, detail = r.outcome, r.detail
    field = case.get("field")
    if outcome == "rejected" and field is not None:
        # detail is "STATUS_CODE: message"; the message must start with "FIELD: ".
        if not detail.split(": ", 1)[-1].startswith(field + ": "):
            outcome, detail = "error", f"rejected, but not naming {field}: {detail}"
    if outcome == "ok":
        n_out = outside_domain(case["scene"], r.frame["position"])
        rho0 = case["scene"].get("fluid", {}).get("rest_density", 1000.0)
        err = float(np.max(r.frame["density"] / rho0 - 1.0)) if len(r.frame["density"]) else 0.0
        bound = float(case.get("max_density_error", MAX_DENSITY_ERROR))
        if n_out:
            outcome, detail = "unstable", f"{n_out} fluid particles outside the domain at the end"
        elif err > bound:
            outcome, detail = "unstable", f"max density error {err:.3g} > {bound:g} at the end"
        else:
            outcome, detail = "stable", f"max density error {err:.3g}, max speed {r.last_diag.max_speed:.3g} m/s"
    if not server.healthy():
        if outcome not in ("crash",):
            detail = f"{detail}; server unhealthy after the case"
            outcome = "crash"
        rc = server.stop()
        detail = f"{detail} (exit {rc})"
        server.start()
    return {"case": case["name"], "group": case.get("group", ""), "outcome": outcome,
            "expected": case.get("expect", "any"), "steps": r.steps, "sim_time": r.sim_time,
            "wall_seconds": r.wall_seconds, "diagnosis": detail,
            "description": case.get("description", "")}


def matches(row):
    return row["expected"] == "any" and row["outcome"] not in FAILURES or row["outcome"] == row["expected"]


def run_matrix(server, cases, deadline_s, log=print):
    rows = []
    for i, case in enumerate(cases):
        row = run_case(server, case, deadline_s)
        rows.append(row)
        flag = "" if matches(row) else "  << UNEXPECTED"
        log(f"[stability {i + 1}/{len(cases)}] {row['case']}: {row['outcome']} (expected {row['expected']}), "
            f"{row['steps']} steps, t = {row['sim_time']:.4g} s, {row['wall_seconds']:.2f} s wall; "
            f"{row['diagnosis']}{flag}")
    return rows
