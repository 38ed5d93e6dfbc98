#!/usr/bin/env python3
"""Worlds that learned and then lost it: those whose 10-block running mean of performance
(the window of "final performance") peaked at 50% or more and ends more than DROP points
below its peak. Prints condition, sweep point, seed, the peak and where, and the final.
Usage: scripts/lost.py RUN_DIR [DROP=15]"""
import collections, sys

import curves

drop = float(sys.argv[2]) if len(sys.argv) > 2 else 15.0
axes, rows = curves.read(sys.argv[1])
per_world = collections.defaultdict(list)
for r in rows:
    key = (r["condition"], tuple(f"{a} = {r[a]}" for a in axes), int(r["seed"]))
    per_world[key].append((int(r["trial"]), float(r["perf"])))
found = 0
for (cond, point, seed), rows in sorted(per_world.items()):
    rows.sort()
    run = [(rows[i][0], sum(p for _, p in rows[i - 9 : i + 1]) / 10) for i in range(9, len(rows))]
    if not run:
        continue
    at, peak = max(run, key=lambda x: x[1])
    final = run[-1][1]
    if peak >= 50 and final < peak - drop:
        found += 1
        where = ", ".join(point)
        print(f"{cond}{', ' + where if where else ''}, seed {seed}: peak {peak:.1f}% at {at} trials, final {final:.1f}%")
if not found:
    print(f"no world lost more than {drop:g} points from a peak of 50% or more")
