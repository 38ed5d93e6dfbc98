#!/usr/bin/env bash
# The check to run once on a fresh machine with a hardware GPU, in at most 8 minutes:
#   scripts/gpu-check.sh results/gpu/<gpu-name>.csv
# 1. release build; 2. the GPU tests with the adapter required (a missing adapter fails
# instead of skipping), both kernels; 3. both kernels at 30, 1,024, 4,096, 16,384 and 65,536
# worlds, and the CPU backend at 64 worlds beside them (repeats interleaved, ratios printed).
# Every timing goes to the one CSV named by the argument:
#   backend,kernel,n_worlds,steps,seconds,kernel_seconds,world_steps_per_s,gbps,peak_fraction
# (gbps: weight traffic over the device's kernel time, from the program's own
# backend::gpu::weight_bytes_per_step; peak_fraction: for the GPUs `bench` knows by name, or
# set PEAK_GBPS). The log, with the adapter and the tables, goes next to it as .log.
# Each phase has its own time limit, so the CSV holds whatever finished.
set -uo pipefail
csv="${1:?usage: scripts/gpu-check.sh OUT.csv}"
cd "$(dirname "$0")/.."
mkdir -p "$(dirname "$csv")"
log="${csv%.csv}.log"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
peak=()
if [ -n "${PEAK_GBPS:-}" ]; then peak=(--peak-gbps "$PEAK_GBPS"); fi
start=$SECONDS
say() { echo "== $* ($((SECONDS - start)) s)" | tee -a "$log"; }

: >"$log"
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.memory --format=csv 2>/dev/null
  vulkaninfo --summary 2>/dev/null | sed -n '/Devices:/,$p'; } >>"$log" 2>&1

# The limits add up to 480 s: build 150, tests (and their build) 150, benchmarks 180.
say "build"
timeout --kill-after=5 150 cargo build --release --bins 2>&1 | tail -n 3 | tee -a "$log"

say "GPU tests, CUMULEARN_REQUIRE_GPU=1"
CUMULEARN_REQUIRE_GPU=1 timeout --kill-after=5 150 cargo test --release --test layout --test kernels --test backends \
    -- --nocapture 2>&1 | grep -E "^test |test result|worst|diverged|panicked" | tee -a "$log"

bench() {
    timeout --kill-after=5 "$1" ./target/release/cumulearn bench "${@:2}" ${peak[@]+"${peak[@]}"} 2>&1 | tee -a "$log"
}
say "CPU and both kernels at 64 worlds"
bench 40 --backend cpu,gpu --gpu-kernel invocation,workgroup --worlds 64 --steps 500000 --repeats 3 \
    --out "$tmp/1.csv"
say "both kernels: latency at 30 worlds"
bench 50 --backend gpu --gpu-kernel invocation,workgroup --worlds 30 --steps 150000 --repeats 3 --out "$tmp/2.csv"
say "both kernels: throughput"
bench 90 --backend gpu --gpu-kernel invocation,workgroup --worlds 1024,4096,16384,65536 --steps 8000000 \
    --repeats 3 --out "$tmp/3.csv"

# One CSV: the header once, then every row.
first=1
: >"$csv"
for f in "$tmp"/1.csv "$tmp"/2.csv "$tmp"/3.csv; do
    [ -s "$f" ] || continue
    if [ $first = 1 ]; then cat "$f"; first=0; else tail -n +2 "$f"; fi
done >"$csv"
rows=$(wc -l <"$csv")
say "done: $((rows > 0 ? rows - 1 : 0)) rows in $csv"
