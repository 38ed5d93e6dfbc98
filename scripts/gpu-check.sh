#!/usr/bin/env bash
# On a machine with a real GPU: build in release, run the GPU tests with the adapter required
# (a missing adapter fails instead of skipping), then benchmark the GPU backend from 1,024 to
# 65,536 worlds and the CPU backend beside it. Results go under $OUT (default: ./gpu-check).
#
# Roofline: a learning step of one world reads and writes 33,720 bytes of weights
# (backend::gpu::weight_bytes_per_step, docs/gpu.md); achieved bandwidth = world-steps/s
# times that, written to roofline.txt next to the device's peak from nvidia-smi.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-gpu-check}"
mkdir -p "$out"
bytes_per_step=33720

{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.memory --format=csv || true; vulkaninfo --summary 2>/dev/null | sed -n '/Devices:/,$p' || true; } >"$out/device.txt" 2>&1

cargo build --release --all-targets 2>&1 | tail -n 3
export CUMULEARN_REQUIRE_GPU=1
cargo test --release --test layout --test kernels --test backends -- --nocapture 2>&1 | tee "$out/tests.txt"
# The long learning-curve comparison (16+ worlds, 20,000 trials), ignored in CI on llvmpipe.
timeout 300 cargo test --release --test backends -- --ignored --nocapture 2>&1 | tee "$out/tests-long.txt" || echo "long comparison did not finish in 300 s" | tee -a "$out/tests-long.txt"

./target/release/cumulearn bench --backend gpu --worlds 1024,4096,16384,65536 --steps 8000000 --repeats 3 --out "$out/bench-gpu.csv" --force 2>&1 | tee "$out/bench-gpu.txt"
./target/release/cumulearn bench --backend cpu --worlds 1024,4096 --steps 2000000 --repeats 3 --out "$out/bench-cpu.csv" --force 2>&1 | tee "$out/bench-cpu.txt"

# The backend name may hold commas: count the numeric columns from the end.
awk -F, -v b="$bytes_per_step" 'NR > 1 { printf "%s worlds: %.3g world-steps/s, %.1f GB/s of weights\n", $(NF-3), $NF, $NF * b / 1e9 }' "$out/bench-gpu.csv" | tee "$out/roofline.txt"
