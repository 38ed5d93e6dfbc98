#!/bin/bash
# Two builds compared on a machine whose speed drifts (docs/cpu.md, "The step as a chain of
# dependent operations"): A and B at once, one pinned to each core, then swapped, ROUNDS times;
# prints each round's mean rates and B/A for both placements.
#   scripts/paired-bench.sh A B [ROUNDS]
# ISA_A, ISA_B: CUMULEARN_ISA for each (avx2 if unset); ENV_A, ENV_B: more of each one's
# environment, as NAME=VALUE words (for a build with a run-time switch, A and B the same file).
set -euo pipefail
A=$1; B=$2; R=${3:-3}
run() { env ${4:-} CUMULEARN_ISA=$3 taskset -c "$2" "$1" bench --backend cpu --worlds 64 --steps "${STEPS:-2000000}" \
    --repeats 3 --threads 1 2>/dev/null | awk 'NR==2{print $(NF-4)}'; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
for r in $(seq "$R"); do
  run "$A" 0 "${ISA_A:-avx2}" "${ENV_A:-}" > "$tmp/a" & run "$B" 1 "${ISA_B:-avx2}" "${ENV_B:-}" > "$tmp/b" & wait
  a1=$(cat "$tmp/a"); b1=$(cat "$tmp/b")
  run "$B" 0 "${ISA_B:-avx2}" "${ENV_B:-}" > "$tmp/b" & run "$A" 1 "${ISA_A:-avx2}" "${ENV_A:-}" > "$tmp/a" & wait
  a2=$(cat "$tmp/a"); b2=$(cat "$tmp/b")
  python3 -c "print(f'round $r: A {($a1+$a2)/2:,.0f}  B {($b1+$b2)/2:,.0f}  B/A {$b1/$a1:.3f} {$b2/$a2:.3f}')"
done
