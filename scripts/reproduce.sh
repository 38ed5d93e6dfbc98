#!/usr/bin/env bash
# Regenerates results/: Figs. 3–6 of the paper, the shoulder-on-mouth reading, both readings of
# the TD errors, the sensitivity studies, the trap runs and the example sweep, with their figures.
# Usage: scripts/reproduce.sh [--backend cpu|gpu|auto]   (wall times: results/README.md)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
bin=target/release/cumulearn
for name in fig3 shoulder-at-mouth td-previous td-previous-at-mouth \
    sens-geometry sens-eat-radius sens-hand sens-fovea sens-test-noise fig6 noisy-distractor \
    trap-flicker trap-salience trap-horizon sub-tasks-re trap-progress trap-progress-rising; do
    extra=()
    # Fig. 3 keeps early stages of seed 1 of each condition for `render --from-block`.
    [ "$name" = fig3 ] && extra=(--snapshot-every 5000 --snapshot-until 50000)
    "$bin" reproduce "$name" --force -q "${extra[@]}" "$@"   # writes results/$name and its figures
done
# The trap runs' figures for every point, not only the best four.
for name in trap-flicker trap-salience trap-horizon sub-tasks-re; do
    "$bin" plot "results/$name" --top 10 > /dev/null
done
# A second sample of trap-salience's decisive point (results/README.md says why).
"$bin" reproduce trap-salience --force -q --out results/trap-salience-711 --set run.first_seed=711 \
    --set 'sweep.axes={"world.distractor_flicker" = [0.85], "learning.distractor_gain" = [13.0]}' "$@"
# The example sweep with its successive halving and in full.
"$bin" sweep --config configs/sweep-example.toml --out results/sweep-halving --force -q "$@"
"$bin" sweep --config configs/sweep-example.toml --out results/sweep-full --force -q \
    --set 'sweep.halving.rungs=[]' "$@"
for name in sweep-halving sweep-full; do
    "$bin" plot "results/$name" --top 3 > /dev/null
done
