#!/usr/bin/python3
"""Writes bounds for run_validation.py --bounds from a measured runs.csv: for every run and error
metric, bound = FACTOR x |measured| + SLACK (absolute slack for tiny errors).

usage: make_bounds.py DIR/runs.csv > validation/bounds_quick.json
Regenerate only when a change is meant to alter the accuracy, and say why in the commit.
"""
import csv
import datetime
import json
import os
import sys

FACTOR, SLACK = 1.4, 0.002
# The error metrics the bounds guard (p_bottom_ratio is a ratio near 1, not an error).
METRICS = {
    "hydrostatic_tank": ["p_l1", "p_linf", "p_l1_final", "v_rms", "floor_p_err"],
    "dam_break_2d": ["front_rms_T2.5", "front_rms_T3", "height_rms"],
    "elliptical_drop": ["b_rel_err", "ke_drift"],
    "taylor_green": ["decay_rel_err", "linf_t2", "l1_t2"],
    "poiseuille": ["u_l1"],
    "spheric_test2": ["h2_rms", "h4_rms", "p1_first_err", "p1_peak_err", "p3_peak_err",
                      "p1_spike_ratio", "max_density_error"],
}


def main(path):
    bounds = {}
    for row in csv.DictReader(open(path)):
        for m in METRICS.get(row["case"], []):
            if row.get(m):
                key = f"{row['resolution']} {row['setting']}"
                bound = FACTOR * abs(float(row[m])) + SLACK
                bounds.setdefault(row["case"], {}).setdefault(m, {})[key] = float(f"{bound:.4g}")
    bounds["_comment"] = (f"upper bounds on |metric| per 'resolution setting', {FACTOR} x the value measured "
                          f"in quick mode + {SLACK}; written by validation/make_bounds.py from {os.path.basename(path)} "
                          f"on {datetime.date.today()}")
    json.dump(bounds, sys.stdout, indent=1, sort_keys=True)
    print()


if __name__ == "__main__":
    main(sys.argv[1])
