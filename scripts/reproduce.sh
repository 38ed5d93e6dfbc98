#!/usr/bin/env bash
# Regenerates results/: Figs. 3–6 of the paper, the shoulder-on-mouth reading, both readings of
# the TD errors and the sensitivity studies, with their figures.
# Usage: scripts/reproduce.sh [--backend cpu|gpu|auto]   (wall times: results/README.md)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
bin=target/release/cumulearn
for name in fig3 shoulder-at-mouth td-previous td-previous-at-mouth \
    sens-geometry sens-eat-radius sens-hand sens-fovea sens-test-noise fig6 noisy-distractor \
    trap-flicker trap-salience trap-horizon sub-tasks-re; do
    extra=()
    # Fig. 3 keeps early stages of seed 1 of each condition for `render --from-block`.
    [ "$name" = fig3 ] && extra=(--snapshot-every 5000 --snapshot-until 50000)
    "$bin" reproduce "$name" --force -q "${extra[@]}" "$@"   # writes results/$name and its figures
done
