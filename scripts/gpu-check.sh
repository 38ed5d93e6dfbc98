#!/usr/bin/env bash
# The check to run once on a fresh machine with a hardware GPU, where this tree is built:
#   scripts/gpu-check.sh OUTDIR
# Builds the bundle (scripts/gpu-bundle.sh) into a temporary directory and runs it: the
# environment, the adapter, `cumulearn check` and the benchmarks, into OUTDIR/<gpu>.csv and
# OUTDIR/<gpu>.log, in at most 7 minutes after the build (scripts/bundle/run.sh). On a bare
# machine (no Rust, no network) build the bundle elsewhere and run DIR/run.sh OUTDIR there.
set -euo pipefail
out="${1:?usage: scripts/gpu-check.sh OUTDIR}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$(dirname "$0")/gpu-bundle.sh" "$tmp/bundle"
"$tmp/bundle/run.sh" "$out"
