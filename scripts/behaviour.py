#!/usr/bin/env python3
"""Behaviour metrics of a run (Figs. 4-5): per condition, the mean over seeds of each metric
at chosen trials, and when each reinforcement peaks. Usage: scripts/behaviour.py RUN_DIR"""
import collections, csv, sys

rows = list(csv.DictReader(open(f"{sys.argv[1]}/curves.csv")))
by = collections.defaultdict(list)
for r in rows:
    by[(r["condition"], int(r["trial"]))].append(r)
trials = sorted({t for (_, t) in by})
keys = ["perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"]
for cond in ["extrinsic", "sub-tasks", "intrinsic"]:
    if (cond, trials[0]) not in by:
        continue
    mean = {t: {k: sum(float(r[k]) for r in by[(cond, t)]) / len(by[(cond, t)]) for k in keys} for t in trials}
    print(f"## {cond}")
    print("| trials | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for t in [500, 2000, 5000, 10000, 20000, 50000, 100000, 200000, trials[-1]]:
        if t in mean:
            print(f"| {t} | " + " | ".join(f"{mean[t][k]:.3g}" for k in keys) + " |")
    for k in ["r_food", "r_distr", "r_touch"]:
        peak = max(trials, key=lambda t: mean[t][k])
        print(f"- {k}: peak {mean[peak][k]:.3f} at {peak} trials, {mean[trials[-1]][k]:.4f} at {trials[-1]}")
    low = min((t for t in trials if t <= 50000), key=lambda t: mean[t]["l_distr"])
    print(f"- l_distr: lowest {mean[low]['l_distr']:.1f}% at {low} trials (first 50k), {mean[trials[-1]]['l_distr']:.1f}% at {trials[-1]}")
    print()
