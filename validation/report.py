"""Writes the suite's outputs: runs.csv, stability.csv, one PNG per case (error against wall-clock
run time, log-log) and report.md (goals, results, convergence orders, run and stability tables)."""
import csv
import datetime
import json
import math
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cases import METRIC_COLUMNS, log_slope  # noqa: E402

RUN_COLUMNS = ["case", "resolution", "setting", "particles", "steps", "wall_seconds"]
RUN_EXTRA = ["spacing", "solid", "client_seconds", "status", "detail"]
STABILITY_COLUMNS = ["case", "group", "outcome", "expected", "steps", "sim_time", "wall_seconds", "diagnosis"]


def fmt(v, digits=4):
    if v is None or v == "":
        return ""
    if isinstance(v, float):
        if math.isnan(v):
            return ""
        return f"{v:.{digits}g}"
    return str(v)


def save_rows(out, rows, stab_rows):
    """The raw results as DIR/results.json, so the report can be re-rendered without rerunning."""
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump({"runs": rows, "stability": stab_rows}, f, indent=1)


def write_csv(path, columns, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([fmt(r.get(c), 6) for c in columns])


def by_setting(rows):
    groups = defaultdict(list)
    for r in rows:
        groups[r["setting"]].append(r)
    return groups


def error_metrics(case):
    """The case's metrics that are errors (-> 0 when exact), for orders and plots."""
    return [m for m in case.metric_info if m not in getattr(case, "not_errors", ())]


def cell(text):
    return str(text).replace("|", "\\|")


def orders(case, rows):
    """{setting: {metric: order}} from the runs that finished (>= 2 resolutions)."""
    out = {}
    for setting, rs in by_setting(rows).items():
        ok = [r for r in rs if r["status"] == "ok"]
        out[setting] = {m: log_slope([r["spacing"] for r in ok], [abs(r.get(m, float("nan"))) for r in ok])
                        for m in error_metrics(case)}
    return out


# Axis names for the plotted metrics: what is measured and in which unit (every error is relative,
# so its unit is the scale it is divided by). cases.py's metric_info has the full definitions.
AXIS_LABELS = {
    "p_l1": "pressure error, L1 (of ρ₀gH)",
    "p_linf": "pressure error, L∞ (of ρ₀gH)",
    "p_l1_final": "pressure error at t = 2 s, L1 (of ρ₀gH)",
    "v_rms": "spurious speed v_rms (of √(gH))",
    "front_rms_T2.5": "front error, RMS over T ≤ 2.5 (of a)",
    "front_rms_T3": "front error, RMS over T ≤ 3 (of a)",
    "height_rms": "column height error, RMS (of 2a)",
    "b_rel_err": "semi-axis error |Δb| (of b)",
    "ke_drift": "kinetic energy drift, |ΔKE| (of KE₀)",
    "decay_rel_err": "decay rate error (of 8π²ν)",
    "linf_t2": "max|v| error at t = 2 s (of U e^{bt})",
    "l1_t2": "speed error at t = 2 s, L1 (of mean |v|)",
    "u_l1": "velocity error, L1 (of u_max)",
    "floor_p_err": "floor sensor error (of ρ₀gH)",
    "h2_rms": "H2 water height error, RMS (m)",
    "h4_rms": "H4 water height error, RMS (m)",
    "p1_first_err": "P1 arrival error, |Δt| (s)",
    "p1_peak_err": "P1 10 ms peak error (of 11.2 kPa)",
    "p3_peak_err": "P3 10 ms peak error (of 6.56 kPa)",
    "p1_spike_ratio": "P1 max after impact (of 2 × 11.2 kPa)",
    "max_density_error": "max density error (of ρ₀)",
}


def plot_case(path, case, rows):
    """Error against run time, one panel per error metric, log-log. A signed metric is plotted
    as its magnitude (the axis says so); the legend sits under the panels, so it hides no point."""
    metrics = error_metrics(case)
    ncols = min(len(metrics), 4)
    nrows = math.ceil(len(metrics) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.0 * ncols, 4.4 * nrows), squeeze=False)
    for ax in axes.flat[len(metrics):]:
        ax.set_visible(False)
    handles = {}
    for ax, m in zip(axes.flat, metrics):
        for k, (setting, rs) in enumerate(by_setting(rows).items()):
            pts = [(r["wall_seconds"], abs(r[m]), r["resolution"]) for r in rs
                   if r["status"] == "ok" and r.get(m) not in (None, 0.0) and math.isfinite(r[m])]
            if not pts:
                continue
            x, y, lab = zip(*pts)
            (line,) = ax.plot(x, y, "o-", label=setting if setting != "default" else "sphd")
            handles.setdefault(line.get_label(), line)
            # Resolution labels alternate above and below the points, so neighbours do not overlap.
            for xi, yi, li in pts:
                ax.annotate(li, (xi, yi), textcoords="offset points", fontsize=6, color=line.get_color(),
                            xytext=(4, 4 if k % 2 == 0 else -9))
        peer_info = getattr(case, "peer", None)
        if peer_info and m == peer_info["metric"]:
            x, y = zip(*peer_info["points"])
            (peer,) = ax.plot(x, y, "s--", color="grey", label=peer_info["label"])
            goal = ax.axhline(peer_info["goal"], color="red", lw=0.8, ls=":",
                              label=f"goal {peer_info['goal']:g}")
            handles.setdefault(peer.get_label(), peer)
            handles.setdefault(goal.get_label(), goal)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("run time, s (StepSession wall seconds)")
        ax.set_ylabel(AXIS_LABELS.get(m, m))
        ax.grid(True, which="both", lw=0.3)
    ncol = min(len(handles), 4) or 1
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=ncol, fontsize=8,
               frameon=False)
    rows_of_legend = math.ceil(len(handles) / ncol) if handles else 0
    fig.suptitle(f"{case.title}: error against run time", fontsize=11)
    fig.tight_layout(rect=(0, (0.05 + 0.05 * rows_of_legend) / nrows, 1, 1 - 0.06 / nrows))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def assess(case, rows):
    """(text, met) for the case's goal: met True/False, None when it could not be judged."""
    metric, where, limit = case.goal_check
    ok = [r for r in rows if r["status"] == "ok" and r.get(metric) is not None]
    parts, verdicts = [], []
    for setting, rs in by_setting(ok).items():
        if where == "finest":
            r = min(rs, key=lambda r: r["spacing"])
        else:
            hits = [r for r in rs if r["resolution"] == where]
            if not hits:
                continue
            r = hits[0]
        name = "" if setting == "default" else f"{setting}: "
        if limit is None:
            o = orders(case, rs)[setting][metric]
            verdicts.append(o > 0)
            parts.append(f"{name}{metric} = {abs(r[metric]):.3g} at {r['resolution']}, order {o:.2f}")
        else:
            verdicts.append(abs(r[metric]) < limit)
            parts.append(f"{name}{metric} = {abs(r[metric]):.3g} at {r['resolution']} (goal < {limit:g})")
    met = all(verdicts) if verdicts else None
    return "; ".join(parts) or "no finished run", met


def write_all(out, cases, rows, stab_rows, *, mode, source, total_seconds, version, bounds,
              bound_violations, failures, threads=1):
    write_csv(os.path.join(out, "runs.csv"), RUN_COLUMNS + METRIC_COLUMNS + RUN_EXTRA, rows)
    write_csv(os.path.join(out, "stability.csv"), STABILITY_COLUMNS, stab_rows)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    L = [f"# sphd validation report ({mode} mode)", "",
         f"{now}; sphd {version}; series from **{source}** (probes: the server's Scene.probes via GetProbes; "
         f"frames: GetFrame and the probe definitions evaluated with numpy); {total_seconds:.0f} s in all. "
         "Run time = the sum of the StepSession replies' `wall_seconds` (stepping only); `client s` adds "
         "session creation, RPCs and frame downloads as the client saw them. One session at a time, "
         f"{threads} OpenMP thread(s), on a shared 2-core machine (timings carry its noise).", ""]
    L += ["**Status: " + ("all runs finished" if not failures else f"{len(failures)} failure(s)") + "**", ""]
    for f in failures:
        L.append(f"* FAIL: {f}")
    if failures:
        L.append("")
    L += ["## Summary", "", "| case | goal | reached | met | convergence order (primary metric, per setting) |",
          "|---|---|---|---|---|"]
    for case in cases:
        rs = [r for r in rows if r["case"] == case.name]
        text, met = assess(case, rs)
        od = orders(case, rs)
        otext = "; ".join(f"{'' if s == 'default' else s + ': '}{v[case.primary]:.2f}" for s, v in od.items())
        L.append(f"| {cell(case.title)} | {cell(case.goal)} | {cell(text)} | {'yes' if met else 'no' if met is False else '?'} | "
                 f"{case.primary}: {otext} |")
    L.append("")
    for case in cases:
        rs = [r for r in rows if r["case"] == case.name]
        order = list(dict.fromkeys(r["setting"] for r in rs))
        rs.sort(key=lambda r: (order.index(r["setting"]), -r["spacing"]))
        png = f"{case.name}.png"
        plot_case(os.path.join(out, png), case, rs)
        L += [f"## {case.title}", "", f"**Set-up.** {case.parameters}.", "",
              "**Reference data** (copied unchanged from shared/refdata into validation/refdata/, sources in "
              "their comment lines): " + ", ".join(f"`refdata/{n}`" for n in case.refdata) + ".", "",
              "**Metrics.**", ""]
        L += [f"* `{m}`: {d}" for m, d in case.metric_info.items()]
        L += ["", "| resolution | setting | particles (fluid+solid) | steps | run s | client s | status | "
              + " | ".join(case.metric_info) + " |",
              "|---|---|---|---|---|---|---|" + "---|" * len(case.metric_info)]
        for r in rs:
            L.append(f"| {r['resolution']} | {r['setting']} | {r['particles']}+{r['solid']} | {r['steps']} | "
                     f"{r['wall_seconds']:.2f} | {r['client_seconds']:.2f} | {cell(r['status'])} | "
                     + " | ".join(fmt(r.get(m)) for m in case.metric_info) + " |")
        L += ["", "Observed order (least-squares slope of log |error| against log dx):", ""]
        for s, v in orders(case, rs).items():
            L.append(f"* {s}: " + ", ".join(f"{m} {o:.2f}" for m, o in v.items()))
        peer_info = getattr(case, "peer", None)
        if peer_info:
            L += ["", peer_info["text"] + ": "
                  + ", ".join(f"{e:.3f} in {t:g} s" for t, e in peer_info["points"]) + "."]
        L += ["", f"![{case.title}]({png})", ""]
    if stab_rows:
        L += ["## Stability matrix", "", "| case | group | outcome | expected | steps | sim time s | run s | diagnosis |",
              "|---|---|---|---|---|---|---|---|"]
        for r in stab_rows:
            L.append(f"| {r['case']} | {r['group']} | {r['outcome']} | {r['expected']} | {r['steps']} | "
                     f"{fmt(r['sim_time'])} | {r['wall_seconds']:.2f} | {cell(r['diagnosis'])} |")
        L.append("")
    L += ["## Notes", "",
          "* No probe kind measures velocity, so the Taylor-Green l1 and the Poiseuille profile need one final "
          "frame each; every other series comes from probes (or, without server probes, from frames).",
          "* The engine has no density diffusion, particle shifting, transport velocity or background pressure "
          "(PySPH's TVF uses the last two for Taylor-Green and Poiseuille), no wall-pressure extrapolation "
          "(Adami et al. 2012) and no bed friction; the set-ups use what the scene format offers.",
          "* Poiseuille runs scenes/poiseuille.json's scaling of PySPH's set-up (nu and F x 10, same "
          "geometry and Reynolds number, time / 10), checked against refdata u_t100s x 10.", ""]
    if bounds is not None:
        L += ["## Bounds", "", f"{len(bound_violations)} of the given bounds exceeded.", ""]
        L += [f"* {v}" for v in bound_violations]
        L.append("")
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(L))


def main(argv):
    """Re-renders DIR/report.md, the CSVs and plots from DIR/results.json:
    report.py DIR MODE SOURCE TOTAL_SECONDS VERSION."""
    import cases
    out, mode, source, total, version = argv
    data = json.load(open(os.path.join(out, "results.json")))
    names = {r["case"] for r in data["runs"]}
    write_all(out, [c for c in cases.CASES if c.name in names], data["runs"], data["stability"], mode=mode,
              source=source, total_seconds=float(total), version=version, bounds=None, bound_violations=[],
              failures=[f"{r['case']} {r['resolution']} {r['setting']}: {r['status']} ({r['detail']})"
                        for r in data["runs"] if r["status"] != "ok"])


if __name__ == "__main__":
    main(sys.argv[1:])


def compact_table(cases, rows):
    """One line per run with the case's metrics, for docs/validation.md's table of every run."""
    L = ["| case | resolution | setting | particles | run s | errors |", "|---|---|---|---|---|---|"]
    for case in cases:
        rs = [r for r in rows if r["case"] == case.name]
        order = list(dict.fromkeys(r["setting"] for r in rs))
        for r in sorted(rs, key=lambda r: (order.index(r["setting"]), -r["spacing"])):
            errs = ", ".join(f"{m} {fmt(r.get(m), 3)}" for m in case.metric_info if r.get(m) is not None)
            L.append(f"| {case.name} | {r['resolution']} | {r['setting']} | {r['particles']} | "
                     f"{r['wall_seconds']:.1f} | {errs or r['status']} |")
    return "\n".join(L)
