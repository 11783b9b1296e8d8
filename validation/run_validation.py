#!/usr/bin/python3
"""sphd validation suite: reference cases and the stability matrix, run through the real server.

usage: run_validation.py --sphd build/bin/sphd --out DIR [--quick|--full] [--cases a,b]
                         [--bounds FILE] [--measure auto|probes|frames] [--no-stability]

Starts its own sphd, runs every case x resolution x setting as a session over gRPC, and writes
DIR/report.md, DIR/runs.csv, DIR/stability.csv and DIR/<case>.png (error against wall-clock run
time). Exit status: 0 all good; 1 the server crashed, a run hung, a frame had NaN, a run failed
otherwise, or (with --bounds) a metric passed its bound; 2 usage.
"""
import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import cases as case_defs  # noqa: E402
import measure  # noqa: E402
import report  # noqa: E402
import stability  # noqa: E402
from runner import run_session  # noqa: E402
from sphd_client import Server, new_work_dir  # noqa: E402


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sphd", required=True, help="the sphd binary")
    p.add_argument("--out", required=True, help="folder for the report, CSVs and plots")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="coarse resolutions, < 3 min (default)")
    mode.add_argument("--full", action="store_true", help="the full resolutions (docs/validation.md), < 30 min")
    p.add_argument("--cases", default="", help="comma-separated case names (default all): "
                   + ",".join(c.name for c in case_defs.CASES))
    p.add_argument("--bounds", help="JSON {case: {metric: upper bound}}; exceeding one fails")
    p.add_argument("--measure", default="auto", choices=["auto", "probes", "frames"],
                   help="where series come from: server probes (GetProbes), frames, or probes if supported")
    p.add_argument("--no-stability", action="store_true", help="skip the stability matrix")
    p.add_argument("--threads", type=int, default=1,
                   help="OpenMP threads of the one stepping session (1: steady timings on a shared machine)")
    p.add_argument("--run-deadline", type=float, default=0, help="wall seconds per run (0: 300 quick, 1200 full)")
    a = p.parse_args(argv)
    a.quick = not a.full
    if not a.run_deadline:
        a.run_deadline = 300.0 if a.quick else 1200.0
    return a


def main(argv):
    args = parse_args(argv)
    selected = case_defs.CASES
    if args.cases:
        names = [n.strip() for n in args.cases.split(",") if n.strip()]
        unknown = [n for n in names if n not in case_defs.CASE_BY_NAME]
        if unknown:
            print(f"unknown case(s): {', '.join(unknown)}", file=sys.stderr)
            return 2
        selected = [case_defs.CASE_BY_NAME[n] for n in names]
    bounds = json.load(open(args.bounds)) if args.bounds else None
    os.makedirs(args.out, exist_ok=True)

    t0 = time.monotonic()
    server = Server(os.path.abspath(args.sphd), new_work_dir(), threads_per_session=args.threads)
    server.start()
    source = measure.make_source(server, args.measure)
    mode = "quick" if args.quick else "full"
    print(f"sphd {server.info.version}: {mode} mode, series from {source.name}, "
          f"{args.threads} threads per session", flush=True)

    failures = []
    rows = []
    all_runs = [(c, r) for c in selected for r in c.runs(args.quick)]
    for i, (case, run) in enumerate(all_runs):
        # A case whose finest run is long says so (min_deadline_s); --run-deadline bounds the rest.
        deadline = max(args.run_deadline, getattr(case, "min_deadline_s", 0.0))
        res = run_session(server, case.scene(run), case.t_end, case.sample_dt, source=source,
                          probes=case.probes(run), deadline_s=deadline)
        row = {"case": case.name, "resolution": run.resolution, "setting": run.setting,
               "spacing": run.spacing, "particles": res.num_fluid, "solid": res.num_solid,
               "steps": res.steps, "wall_seconds": res.wall_seconds, "client_seconds": res.client_seconds,
               "status": res.outcome, "detail": res.detail}
        if res.outcome == "ok":
            row.update(case.metrics(run, res.series, res.frame, res.session))
        else:
            failures.append(f"{case.name} {run.resolution} {run.setting}: {res.outcome} ({res.detail})")
            if res.outcome in ("crash", "hang") or not server.healthy():
                server.restart()
        rows.append(row)
        report.save_rows(args.out, rows, [])
        shown = ", ".join(f"{m}={row[m]:.4g}" for m in case.metric_info if m in row)
        print(f"[{i + 1}/{len(all_runs)}] {case.name} {run.resolution} {run.setting}: {res.outcome}, "
              f"{res.num_fluid}+{res.num_solid} particles, {res.steps} steps, {res.wall_seconds:.2f} s "
              f"(client {res.client_seconds:.2f} s) {shown or res.detail}", flush=True)

    bound_violations = check_bounds(rows, bounds) if bounds else []
    failures += bound_violations

    stab_rows = []
    if not args.no_stability:
        import stability_cases
        stab_rows = stability.run_matrix(server, stability_cases.cases(args.quick), args.run_deadline,
                                         log=lambda s: print(s, flush=True))
        failures += [f"stability {r['case']}: {r['outcome']} ({r['diagnosis']})"
                     for r in stab_rows if r["outcome"] in stability.FAILURES]
        # An outcome other than the one the case expects is a regression too.
        failures += [f"stability {r['case']}: {r['outcome']}, expected {r['expected']}"
                     for r in stab_rows
                     if r["outcome"] not in stability.FAILURES and not stability.matches(r)]

    report.save_rows(args.out, rows, stab_rows)
    rc = server.stop()
    if rc != 0:
        failures.append(f"sphd exited {rc} at shutdown")
    total = time.monotonic() - t0
    report.write_all(args.out, selected, rows, stab_rows, mode=mode, source=source.name,
                     total_seconds=total, version=server.info.version, bounds=bounds,
                     bound_violations=bound_violations, failures=failures, threads=args.threads)
    print(f"wrote {os.path.join(args.out, 'report.md')} ({total:.0f} s in all)")
    for f in failures:
        print(f"FAIL: {f}", file=sys.stderr)
    return 1 if failures else 0


def check_bounds(rows, bounds):
    """{case: {metric: bound}} against every run of the case: |value| <= bound, where bound is a
    number or {"RESOLUTION SETTING": number} (runs without a key are not checked)."""
    out = []
    for row in rows:
        for metric, bound in bounds.get(row["case"], {}).items():
            limit = bound if not isinstance(bound, dict) else bound.get(f"{row['resolution']} {row['setting']}")
            if limit is None:
                continue
            v = row.get(metric)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                out.append(f"{row['case']} {row['resolution']} {row['setting']}: {metric} missing ({row['status']})")
            elif abs(v) > limit:
                out.append(f"{row['case']} {row['resolution']} {row['setting']}: {metric} = {v:.4g} > bound {limit:.4g}")
    return out


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
