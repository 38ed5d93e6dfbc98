#!/bin/bash
# Two builds compared on an experiment's own worlds (docs/cpu.md, "The step's calls inlined"):
# `train` of CONFIG's first TRIALS trials on one thread each, A pinned to core 0 and B to core 1
# at once, then swapped, ROUNDS times; prints the wall seconds, A/B (B's speed over A's) for
# both placements, and whether the two runs' curves.csv are the same bytes.
#   scripts/paired-train.sh A B [ROUNDS]    (CONFIG: configs/fig3.toml; TRIALS: 50000)
set -euo pipefail
A=$1; B=$2; R=${3:-2}; C=${CONFIG:-configs/fig3.toml}; T=${TRIALS:-50000}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
run() { /usr/bin/time -f "%e" -o "$tmp/$3.s" taskset -c "$2" "$1" train --config "$C" --trials "$T" --backend cpu \
    --threads 1 --out "$tmp/$3" -q --force > /dev/null 2>&1; cat "$tmp/$3.s"; }
for r in $(seq "$R"); do
  run "$A" 0 a > "$tmp/ta" & run "$B" 1 b > "$tmp/tb" & wait
  a1=$(cat "$tmp/ta"); b1=$(cat "$tmp/tb")
  run "$B" 0 b > "$tmp/tb" & run "$A" 1 a > "$tmp/ta" & wait
  a2=$(cat "$tmp/ta"); b2=$(cat "$tmp/tb")
  cmp -s "$tmp/a/curves.csv" "$tmp/b/curves.csv" && same=same || same=differ
  python3 -c "print(f'round $r: A {$a1} {$a2} s  B {$b1} {$b2} s  A/B {$a1/$b1:.3f} {$a2/$b2:.3f}  curves $same')"
done
