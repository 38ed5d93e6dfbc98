#!/usr/bin/env python3
"""Behaviour metrics of a run (Figs. 4-5): per condition and sweep point, the mean over seeds
of each metric at chosen trials, and when each reinforcement peaks.
Usage: scripts/behaviour.py RUN_DIR"""
import collections, sys

import curves

axes, rows = curves.read(sys.argv[1])
by = collections.defaultdict(list)
for r in rows:
    point = tuple(r[a] for a in axes)
    by[(r["condition"], point, int(r["trial"]))].append(r)
keys = ["perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"]
points = sorted({p for (_, p, _) in by}, key=lambda p: tuple(float(v) for v in p))
for cond in ["extrinsic", "sub-tasks", "intrinsic"]:
    for point in points:
        trials = sorted(t for (c, p, t) in by if c == cond and p == point)
        if not trials:
            continue
        mean = {t: {k: sum(float(r[k]) for r in by[(cond, point, t)]) / len(by[(cond, point, t)]) for k in keys} for t in trials}
        where = ", ".join(f"{a} = {v}" for a, v in zip(axes, point))
        print(f"## {cond}" + (f" ({where})" if where else ""))
        print("| trials | " + " | ".join(keys) + " |")
        print("|---" * (len(keys) + 1) + "|")
        # The checkpoints, then the last block (once, even when it is one of them).
        for t in sorted({t for t in [500, 2000, 5000, 10000, 20000, 50000, 100000, 200000] if t in mean} | {trials[-1]}):
            print(f"| {t} | " + " | ".join(f"{mean[t][k]:.3g}" for k in keys) + " |")
        for k in ["r_food", "r_distr", "r_touch"]:
            peak = max(trials, key=lambda t: mean[t][k])
            print(f"- {k}: peak {mean[peak][k]:.3f} at {peak} trials, {mean[trials[-1]][k]:.4f} at {trials[-1]}")
        low = min((t for t in trials if t <= 50000), key=lambda t: mean[t]["l_distr"])
        print(f"- l_distr: lowest {mean[low]['l_distr']:.1f}% at {low} trials (first 50k), {mean[trials[-1]]['l_distr']:.1f}% at {trials[-1]}")
        print()
