#!/usr/bin/env bash
# The CPU step's per-stage profile (docs/cpu.md, "Where a step's time goes"), in one command:
# callgrind's instructions per world-step of each stage (against the committed ceilings of
# tests/data/stage_counts.txt), then every instruction set's rdtsc cycles per world-step of
# each stage with the idle time at the blocks' joins, then criterion's time of each stage
# alone. Needs valgrind. Builds with the `profile` feature (the release profile, in target/).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --features profile --test stage_counts
cargo bench --features profile --bench stages -- "$@"
