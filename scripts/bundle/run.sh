#!/usr/bin/env bash
# The first run on a GPU machine, from the bundle scripts/gpu-bundle.sh builds; needs no
# cargo and no network:
#   DIR/run.sh OUTDIR [--quick]
# 1. records the environment (os-release, glibc, nvidia-smi, the Vulkan loader and ICDs);
# 2. unpacks the binary, and the loader's .debs (dpkg -x) when there is no libvulkan.so.1;
# 3. finds an adapter: as found, else with VK_DRIVER_FILES at the usual NVIDIA ICD paths;
#    without one, stops with the loader's debug output (VK_LOADER_DEBUG=all);
# 4. `cumulearn check`: both kernels against the CPU reference;
# 5. the benchmarks: the CPU backend at 64 worlds beside both kernels, both kernels' latency
#    at 30 worlds and throughput at 1,024 to 65,536 worlds, repeats interleaved.
# Writes OUTDIR/<gpu>.csv (every bench row) and OUTDIR/<gpu>.log (everything else), and
# nothing outside OUTDIR but one folder in /tmp. Every phase has its own time limit, all
# within 7 minutes; a phase that fails or runs out of time leaves what the earlier ones
# wrote, and the CSV is rewritten after each benchmark phase. --quick (or CUMULEARN_QUICK=1):
# the same phases at a scale of seconds per phase on a GPU, for testing the bundle itself.
# CUMULEARN_GPU_KERNELS=invocation (or workgroup) checks and times one kernel instead of
# both; CUMULEARN_STOP_AFTER=adapter stops once the adapter is found (tests of the bundle).
# The drivers' shader caches live in CUMULEARN_SHADER_CACHE (default
# /tmp/cumulearn-shader-cache-<uid>), kept for a second run.
# Exit status: 0 when every phase passed, 2 without an adapter, 1 when a later phase failed.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:?usage: run.sh OUTDIR [--quick]}"
quick="${CUMULEARN_QUICK:-0}"
[ "${2:-}" = "--quick" ] && quick=1
mkdir -p "$out" || exit 1
out="$(cd "$out" && pwd)"
tmp="$(mktemp -d /tmp/cumulearn-run.XXXXXX)" || exit 1
start=$SECONDS
deadline=$((start + 420))
failed=0
log="$tmp/run.log" # moved to OUTDIR/<gpu>.log once the adapter has a name
say() { echo "== $* ($((SECONDS - start)) s)" | tee -a "$log"; }
# phase LIMIT CMD...: runs CMD with its output in the log, within LIMIT seconds and what is
# left of the 7 minutes; returns CMD's status (124: out of time).
phase() {
    local limit=$1 left=$((deadline - SECONDS))
    shift
    [ "$left" -lt "$limit" ] && limit=$left
    if [ "$limit" -le 0 ]; then
        say "no time left for: $*"
        return 124
    fi
    timeout --kill-after=5 "$limit" "$@" >>"$log" 2>&1
}

kernels="${CUMULEARN_GPU_KERNELS:-invocation,workgroup}"
# The drivers' shader caches in /tmp: each kernel's pipeline is compiled once, not again for
# every check, batch size and process.
cache="${CUMULEARN_SHADER_CACHE:-/tmp/cumulearn-shader-cache-$(id -u)}"
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH="$cache" __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
export MESA_SHADER_CACHE_DIR="$cache" XDG_CACHE_HOME="$cache" TMPDIR="$tmp"
mkdir -p "$cache"

say "environment"
{
    echo "quick=$quick bundle=$here"
    sed -n '1,200p' "$here/MANIFEST" 2>/dev/null
    cat /etc/os-release 2>/dev/null
    uname -a
    ldd --version 2>&1 | head -n 1
    nproc
    timeout 20 nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.memory --format=csv 2>&1
    timeout 20 nvidia-smi 2>&1 | head -n 20
    echo "libvulkan.so.1: $( (ldconfig -p 2>/dev/null | grep -F 'libvulkan.so.1 ') || echo 'not in ldconfig')"
} >>"$log" 2>&1
icds=()
for d in /usr/local/nvidia/share/vulkan/icd.d /usr/local/nvidia/icd.d /usr/share/vulkan/icd.d /etc/vulkan/icd.d \
    /usr/local/share/vulkan/icd.d /usr/local/etc/vulkan/icd.d /usr/lib/x86_64-linux-gnu/vulkan/icd.d; do
    for f in "$d"/*.json; do
        [ -f "$f" ] && icds+=("$f")
    done
done
{
    echo "ICDs found: ${icds[*]:-none}"
    for f in "${icds[@]}"; do echo "--- $f"; sed -n '1,20p' "$f"; done
} >>"$log" 2>&1

bin="$tmp/cumulearn"
gzip -dc "$here/cumulearn.gz" >"$bin" && chmod +x "$bin" || { say "cannot unpack the binary"; cp "$log" "$out/run.log"; exit 1; }
if ! "$bin" --version >>"$log" 2>&1; then
    # /tmp mounted noexec: the binary and the loader go to OUTDIR/.work instead (removed at
    # the end).
    say "cannot run $bin (/tmp noexec?): working in $out/.work"
    mkdir -p "$out/.work" && mv "$bin" "$log" "$out/.work/" && rm -rf "$tmp"
    tmp="$out/.work" bin="$out/.work/cumulearn" log="$out/.work/run.log"
    export TMPDIR="$tmp"
    "$bin" --version >>"$log" 2>&1 || { say "cannot run the binary"; cp "$log" "$out/run.log"; exit 1; }
fi
ldd "$bin" >>"$log" 2>&1

# The loader: the system's, else the carried packages, unpacked.
# A loader that is there and not empty (a test hides it by mounting /dev/null over it).
have_loader() {
    local f
    for f in $(ldconfig -p 2>/dev/null | sed -n 's/.*libvulkan\.so\.1 .*=> //p') /usr/lib/x86_64-linux-gnu/libvulkan.so.1 \
        /usr/lib64/libvulkan.so.1 /usr/lib/libvulkan.so.1 /lib/x86_64-linux-gnu/libvulkan.so.1; do
        [ -s "$f" ] && return 0
    done
    return 1
}
# dpkg -x, or an ar reader in Python where dpkg is missing.
unpack_deb() {
    if command -v dpkg >/dev/null; then
        dpkg -x "$1" "$2"
    else
        python3 - "$1" "$2" <<'PY'
import io, sys, tarfile
data = open(sys.argv[1], "rb").read()
pos = 8
while pos < len(data):
    name, size = data[pos:pos + 16].decode().strip().rstrip("/"), int(data[pos + 48:pos + 58])
    body = data[pos + 60:pos + 60 + size]
    if name.startswith("data.tar"):
        tarfile.open(fileobj=io.BytesIO(body)).extractall(sys.argv[2])
    pos += 60 + size + (size & 1)
PY
    fi
}
if [ "${CUMULEARN_FORCE_UNPACK:-0}" = 1 ] || ! have_loader; then
    say "no libvulkan.so.1: unpacking the carried loader into $tmp/loader"
    for deb in "$here"/*.deb; do
        unpack_deb "$deb" "$tmp/loader" >>"$log" 2>&1 || say "cannot unpack $deb"
    done
    lib="$(dirname "$(find "$tmp/loader" -name 'libvulkan.so.1' | head -n 1)")"
    export LD_LIBRARY_PATH="$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    echo "LD_LIBRARY_PATH=$LD_LIBRARY_PATH" >>"$log"
fi

# The adapter: as found; where that is none or only a software one while nvidia-smi sees a
# GPU, with VK_DRIVER_FILES at each NVIDIA ICD found (the usual path first).
say "adapter"
probe() {
    local rc
    timeout --kill-after=5 30 "$bin" check --adapter >"$tmp/probe" 2>&1
    rc=$?
    cat "$tmp/probe" >>"$log"
    [ $rc = 0 ] && grep -q '^adapter: ' "$tmp/probe"
}
software() { grep '^adapter: ' "$tmp/probe" | grep -q '(Cpu, '; }
if ! probe || { software && timeout 20 nvidia-smi -L >/dev/null 2>&1; }; then
    candidates=(/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json)
    for f in "${icds[@]}"; do
        case "$f" in *nvidia*) candidates+=("$f") ;; esac
    done
    found=0
    for f in "${candidates[@]}"; do
        [ -f "$f" ] || continue
        say "trying VK_DRIVER_FILES=$f"
        if VK_DRIVER_FILES="$f" probe && ! software; then
            export VK_DRIVER_FILES="$f"
            found=1
            break
        fi
    done
    if [ $found = 0 ] && ! probe; then
        say "no adapter; the loader's debug output follows"
        VK_LOADER_DEBUG=all phase 30 "$bin" check --adapter
        cp "$log" "$out/no-adapter.log"
        exit 2
    fi
fi
name="$(grep '^adapter: ' "$tmp/probe" | sed 's/^adapter: //; s/ (.*//' | tr 'A-Z' 'a-z' | tr -cs 'a-z0-9' '-' | sed 's/^-*//; s/-*$//')"
name="${name:-unknown-gpu}"
csv="$out/$name.csv"
mv "$log" "$out/$name.log" && log="$out/$name.log"
say "adapter $name (VK_DRIVER_FILES=${VK_DRIVER_FILES:-unset})"
if [ "${CUMULEARN_STOP_AFTER:-}" = adapter ]; then
    rm -rf "$tmp"
    exit 0
fi

say "cumulearn check"
if [ "$quick" = 1 ]; then
    phase 150 "$bin" check --quick --gpu-kernel "$kernels" || { rc=$?; failed=1; say "check failed (status $rc)"; }
else
    phase 150 "$bin" check --gpu-kernel "$kernels" || { rc=$?; failed=1; say "check failed (status $rc)"; }
fi

# The benchmarks, one CSV: the header once, then every row, rewritten after each phase.
merge_csv() {
    local first=1 f
    for f in "$tmp"/bench-*.csv; do
        [ -s "$f" ] || continue
        if [ $first = 1 ]; then cat "$f"; first=0; else tail -n +2 "$f"; fi
    done >"$csv"
}
peak=()
[ -n "${PEAK_GBPS:-}" ] && peak=(--peak-gbps "$PEAK_GBPS")
bench() {
    local limit=$1 n=$2
    shift 2
    phase "$limit" "$bin" bench "$@" ${peak[@]+"${peak[@]}"} --out "$tmp/bench-$n.csv" || { rc=$?; failed=1; say "bench $n failed (status $rc)"; }
    merge_csv
}
if [ "$quick" = 1 ]; then
    say "bench 1: CPU and both kernels at 64 worlds"
    bench 60 1 --backend cpu,gpu --gpu-kernel "$kernels" --worlds 64 --steps 3000 --repeats 1
    say "bench 2: both kernels, latency at 30 worlds"
    bench 60 2 --backend gpu --gpu-kernel "$kernels" --worlds 30 --steps 1000 --repeats 1
    say "bench 3: both kernels, throughput"
    bench 60 3 --backend gpu --gpu-kernel "$kernels" --worlds 96 --steps 3000 --repeats 1
else
    say "bench 1: CPU and both kernels at 64 worlds"
    bench 40 1 --backend cpu,gpu --gpu-kernel "$kernels" --worlds 64 --steps 500000 --repeats 3
    say "bench 2: both kernels, latency at 30 worlds"
    bench 50 2 --backend gpu --gpu-kernel "$kernels" --worlds 30 --steps 150000 --repeats 3
    say "bench 3: both kernels, throughput"
    bench 100 3 --backend gpu --gpu-kernel "$kernels" --worlds 1024,4096,16384,65536 --steps 8000000 --repeats 3
fi
rows=$(($(wc -l <"$csv" 2>/dev/null || echo 1) - 1))
say "done: $((rows > 0 ? rows : 0)) rows in $csv; $([ $failed = 0 ] && echo 'every phase passed' || echo 'a phase FAILED')"
rm -rf "$tmp"
exit $failed
