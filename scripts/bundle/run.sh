#!/usr/bin/env bash
# The first run on a GPU machine, from the bundle scripts/gpu-bundle.sh builds; needs no
# cargo and no network:
#   DIR/run.sh OUTDIR [--quick]
# Phases, in the order that matters (a cut loses only the later ones):
# 1. the environment: os-release, glibc, nvidia-smi, the Vulkan loader (and why
#    libvulkan.so.1 does not load, when it does not), every ICD json and the driver's Vulkan
#    libraries (libGLX_nvidia, libnvidia-glvkspirv, ...); the loader's .debs are unpacked
#    (dpkg -x) where there is no libvulkan.so.1;
# 2. the driver without its json: where the driver's libraries exist but no NVIDIA ICD json
#    does, one is written; the driver's library folders go on LD_LIBRARY_PATH;
# 3. the adapter, with its limits and subgroup size: as found, else with VK_DRIVER_FILES and
#    VK_ICD_FILENAMES (loaders before 1.3.207 read only the latter) at each NVIDIA ICD json;
#    a software adapter while `nvidia-smi -L` lists a GPU is refused (exit 3) unless
#    CUMULEARN_ALLOW_SOFTWARE=1: a GPU run spent timing llvmpipe is lost;
#    then the compiler's statistics of both kernels (`check --compiler`, where the binary has
#    it: registers, code size, ... as the driver reports them), on stdout and in the log;
# 4. the throughput: the default kernel at 16,384 worlds, then at 65,536, then the CPU
#    backend at 4,096, each its own process;
# 5. `cumulearn check` of the default kernel, then `check --big`, each its own process;
# 6. each variant of the default kernel at 16,384 worlds on its own, compiled and timed in a
#    process of its own with its own limit, where `bench --help` offers a variant flag
#    (skipped, saying so, where it does not);
# 7. the other kernel's check; both kernels from 30 to 65,536 worlds;
# 8. the arithmetic probes (`check --probes`, where the binary has them);
# 9. nvidia-smi's clocks and throttle reasons after the benchmarks.
# Writes OUTDIR/<gpu>.csv (every bench row, rewritten as each phase ends) and OUTDIR/<gpu>.log
# (everything else), and nothing outside OUTDIR but one folder in /tmp and the shader cache;
# a failed check adds OUTDIR/check-failure-<kernel>-<check>.json (both backends' state and
# weights of its failing worlds where they first differed). Each benchmark's headline rows
# (backend, kernel, variant, worlds, world-steps/s) go to stdout as it ends, and all of them
# again at the end, with the GPU's throughput at 16,384 worlds over the CPU's.
# Every phase has its own time limit (LIMITS below, which `run.sh --limits` prints and the
# MANIFEST holds), cut to what is left of DEADLINE s from the start; the probes then take at
# most PROBES s and the clocks CLOCKS s, whatever is left: 6 minutes in all. A phase that
# fails or runs out of time is marked in the log and the exit status, and the later phases
# still run.
# --quick (or CUMULEARN_QUICK=1): the same phases at a scale of seconds each on a GPU, for
# testing the bundle itself. CUMULEARN_GPU_KERNELS=K[,K2]: K as the default kernel (and K2
# as the other) instead of the adapter's default; CUMULEARN_STOP_AFTER=adapter stops once the
# adapter is chosen; CUMULEARN_DRIVER_DIRS=DIR[:DIR...]: more folders to look in for the
# driver's libraries (searched first). The drivers' shader caches live in
# CUMULEARN_SHADER_CACHE (default /tmp/cumulearn-shader-cache-<uid>), kept for a second run.
# Exit status: 0 when every phase passed, 1 when one failed, 2 without an adapter, 3 for a
# software adapter refused.
set -uo pipefail
# The limits, in seconds: each phase's own, and the deadline from the start that cuts them.
LIMITS="DEADLINE=325 COMPILER=45 GPU_16K=45 GPU_65K=45 CPU=40 CHECK=110 BIG=80 VARIANT=30 OTHER_CHECK=100 LATENCY=40 LADDER=80 PROBES=15 CLOCKS=10"
# shellcheck disable=SC2086
declare $LIMITS
# --quick runs in seconds on a GPU, but is also how the bundle is tested on a software adapter
# (llvmpipe on a few shared cores), whose compilation of a kernel alone can take a minute: its
# limits are QUICK_SCALE times these.
QUICK_SCALE=3
if [ "${1:-}" = --limits ]; then
    echo "limits (s): $LIMITS; worst case $((DEADLINE + 5 + PROBES + 2 + CLOCKS)) s ($QUICK_SCALE times each with --quick)"
    exit 0
fi
here="$(cd "$(dirname "$0")" && pwd)"
out="${1:?usage: run.sh OUTDIR [--quick] | run.sh --limits}"
quick="${CUMULEARN_QUICK:-0}"
[ "${2:-}" = "--quick" ] && quick=1
if [ "$quick" = 1 ]; then
    for l in $LIMITS; do
        declare "${l%%=*}=$((${l#*=} * QUICK_SCALE))"
    done
fi
mkdir -p "$out" || exit 1
out="$(cd "$out" && pwd)"
# A failed check writes its failing worlds to check-failure-<kernel>-<check>.json here.
cd "$out" || exit 1
tmp="$(mktemp -d /tmp/cumulearn-run.XXXXXX)" || exit 1
start=$SECONDS
deadline=$((start + DEADLINE))
failed=0
log="$tmp/run.log" # moved to OUTDIR/<gpu>.log once the adapter has a name
say() { echo "== $* ($((SECONDS - start)) s)" | tee -a "$log"; }
# phase LIMIT CMD...: runs CMD with its output in the log, within LIMIT seconds and what is
# left of the DEADLINE; returns CMD's status (124: out of time).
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
# fail WHAT STATUS: marks the run failed.
fail() {
    failed=1
    say "$1 FAILED (status $2$([ "$2" = 124 ] && echo ': out of time'))"
}

# The drivers' shader caches in /tmp: each kernel's pipeline is compiled once, not again for
# every check, batch size and process.
cache="${CUMULEARN_SHADER_CACHE:-/tmp/cumulearn-shader-cache-$(id -u)}"
export __GL_SHADER_DISK_CACHE=1 __GL_SHADER_DISK_CACHE_PATH="$cache" __GL_SHADER_DISK_CACHE_SKIP_CLEANUP=1
export MESA_SHADER_CACHE_DIR="$cache" XDG_CACHE_HOME="$cache" TMPDIR="$tmp"
mkdir -p "$cache"

# ---- 1. the environment ----
say "environment"
{
    echo "quick=$quick bundle=$here"
    sed -n '1,200p' "$here/MANIFEST" 2>/dev/null
    cat /etc/os-release 2>/dev/null
    uname -a
    ldd --version 2>&1 | head -n 1
    nproc
    timeout 20 nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm,clocks.max.memory --format=csv 2>&1
    timeout 20 nvidia-smi 2>&1 | head -n 20
    echo "nvidia-smi -L: $(timeout 20 nvidia-smi -L 2>&1)"
    echo "libvulkan.so.1 in ldconfig: $( (ldconfig -p 2>/dev/null | grep -F 'libvulkan.so.1 ') || echo none)"
} >>"$log" 2>&1
icds=()
for d in /usr/local/nvidia/share/vulkan/icd.d /usr/local/nvidia/icd.d /usr/share/vulkan/icd.d /etc/vulkan/icd.d \
    /usr/local/share/vulkan/icd.d /usr/local/etc/vulkan/icd.d /usr/lib/x86_64-linux-gnu/vulkan/icd.d; do
    for f in "$d"/*.json; do
        [ -f "$f" ] && icds+=("$f")
    done
done
{
    echo "ICD jsons found: ${icds[*]:-none}"
    for f in "${icds[@]}"; do echo "--- $f"; sed -n '1,20p' "$f"; done
} >>"$log" 2>&1
# The driver's Vulkan libraries: libGLX_nvidia.so.0 is the ICD itself; the others are what it
# loads (the SPIR-V compiler, the GL core, ...). Container runtimes often mount them without
# the json that names them.
driver_dirs=()
IFS=: read -r -a extra <<<"${CUMULEARN_DRIVER_DIRS:-}"
for d in ${extra[@]+"${extra[@]}"} /usr/local/nvidia/lib64 /usr/local/nvidia/lib /usr/lib/x86_64-linux-gnu \
    /usr/lib64 /usr/lib /lib/x86_64-linux-gnu /usr/lib/wsl/lib; do
    [ -d "$d" ] && driver_dirs+=("$d")
done
driver_libs=()
for d in "${driver_dirs[@]}"; do
    for f in "$d"/libGLX_nvidia.so* "$d"/libnvidia-glvkspirv.so* "$d"/libnvidia-glcore.so* "$d"/libnvidia-gpucomp.so* \
        "$d"/libnvidia-tls.so* "$d"/libEGL_nvidia.so* "$d"/libnvidia-vulkan-producer.so* "$d"/libnvidia-ml.so*; do
        [ -e "$f" ] && driver_libs+=("$f")
    done
done
{
    echo "the driver's Vulkan libraries: ${driver_libs[*]:-none}"
    for f in "${driver_libs[@]}"; do ls -l "$f"; done
    echo "in ldconfig: $( (ldconfig -p 2>/dev/null | grep -E 'nvidia|vulkan' | sed 's/^[[:space:]]*//' | tr '\n' ';') || true)"
} >>"$log" 2>&1

bin="$tmp/cumulearn"
if ! { gzip -dc "$here/cumulearn.gz" >"$bin" && chmod +x "$bin"; }; then
    say "cannot unpack the binary"
    cp "$log" "$out/run.log"
    exit 1
fi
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
# Whether libvulkan.so.1 loads, and if not why, in the dynamic linker's words (dlerror).
loader_loads() {
    if command -v python3 >/dev/null; then
        python3 -c 'import ctypes
try:
    ctypes.CDLL("libvulkan.so.1"); print("libvulkan.so.1 loads")
except OSError as e:
    print("libvulkan.so.1 does not load:", e)' 2>&1
    else
        echo "no python3 to try loading libvulkan.so.1 alone"
    fi
}
# That, and where the dynamic linker looked for it on the binary's behalf.
loader_status() {
    loader_loads
    LD_DEBUG=libs timeout 30 "$bin" check --adapter 2>&1 | grep -E 'libvulkan|cannot open|error' | head -n 40
}
echo "the system's loader: $(loader_loads)" >>"$log"
if [ "${CUMULEARN_FORCE_UNPACK:-0}" = 1 ] || ! have_loader; then
    say "no libvulkan.so.1: unpacking the carried loader into $tmp/loader"
    for deb in "$here"/*.deb; do
        unpack_deb "$deb" "$tmp/loader" >>"$log" 2>&1 || say "cannot unpack $deb"
    done
    lib="$(dirname "$(find "$tmp/loader" -name 'libvulkan.so.1' | head -n 1)")"
    export LD_LIBRARY_PATH="$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    echo "LD_LIBRARY_PATH=$LD_LIBRARY_PATH" >>"$log"
    echo "the carried loader: $(loader_loads)" >>"$log"
fi

# ---- 2. the driver without its json ----
nvidia_icds=()
for f in "${icds[@]}"; do
    grep -qi 'nvidia' "$f" && nvidia_icds+=("$f")
done
glx=""
for f in "${driver_libs[@]}"; do
    case "$f" in */libGLX_nvidia.so.0) glx="$f" && break ;; */libGLX_nvidia.so*) [ -z "$glx" ] && glx="$f" ;; esac
done
if [ ${#driver_libs[@]} -gt 0 ]; then
    say "the driver's libraries"
    dirs=""
    for f in "${driver_libs[@]}"; do
        d="$(dirname "$f")"
        case ":$dirs:" in *":$d:"*) ;; *) dirs="${dirs:+$dirs:}$d" ;; esac
    done
    export LD_LIBRARY_PATH="$dirs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    echo "LD_LIBRARY_PATH=$LD_LIBRARY_PATH" >>"$log"
    if [ ${#nvidia_icds[@]} = 0 ] && [ -n "$glx" ]; then
        mkdir -p "$tmp/icd.d"
        written="$tmp/icd.d/nvidia_icd.json"
        printf '{\n    "file_format_version": "1.0.1",\n    "ICD": {\n        "library_path": "%s",\n        "api_version": "1.3.0"\n    }\n}\n' "$glx" >"$written"
        nvidia_icds+=("$written")
        say "no NVIDIA ICD json beside the driver's libraries: wrote $written"
        cat "$written" >>"$log"
    fi
fi

# ---- 3. the adapter ----
say "adapter"
probe() {
    local rc
    timeout --kill-after=5 30 "$bin" check --adapter >"$tmp/probe" 2>&1
    rc=$?
    cat "$tmp/probe" >>"$log"
    [ $rc = 0 ] && grep -q '^adapter: ' "$tmp/probe"
}
software() { grep '^adapter: ' "$tmp/probe" | grep -q '(Cpu, '; }
gpu_listed=0
timeout 20 nvidia-smi -L 2>/dev/null | grep -q '^GPU ' && gpu_listed=1
chosen=""
if ! probe || { software && [ $gpu_listed = 1 ]; }; then
    candidates=("${nvidia_icds[@]}")
    [ -f /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json ] && candidates+=(/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json)
    for f in ${candidates[@]+"${candidates[@]}"}; do
        say "trying VK_DRIVER_FILES=$f VK_ICD_FILENAMES=$f"
        if VK_DRIVER_FILES="$f" VK_ICD_FILENAMES="$f" probe && { ! software || [ $gpu_listed = 0 ]; }; then
            export VK_DRIVER_FILES="$f" VK_ICD_FILENAMES="$f"
            chosen="$f"
            break
        fi
        # The loader's reasons for passing over this driver.
        VK_DRIVER_FILES="$f" VK_ICD_FILENAMES="$f" VK_LOADER_DEBUG=error,warn,driver timeout 30 "$bin" check --adapter 2>&1 |
            grep -E 'ERROR|WARNING|DRIVER' | head -n 20 >>"$log"
    done
    if [ -z "$chosen" ] && ! probe; then
        say "no adapter; why libvulkan.so.1 does or does not load, then the loader's debug output"
        loader_status >>"$log"
        VK_LOADER_DEBUG=all phase 30 "$bin" check --adapter
        cp "$log" "$out/no-adapter.log"
        rm -rf "$tmp"
        exit 2
    fi
fi
if software && [ $gpu_listed = 1 ]; then
    if [ "${CUMULEARN_ALLOW_SOFTWARE:-0}" != 1 ]; then
        say "refusing the software adapter $(grep '^adapter: ' "$tmp/probe" | sed 's/^adapter: //') while nvidia-smi -L lists a GPU: timing it would spend the GPU's run for nothing (CUMULEARN_ALLOW_SOFTWARE=1 goes on); the log is $out/software-adapter.log"
        VK_LOADER_DEBUG=error,warn,driver timeout 30 "$bin" check --adapter >>"$log" 2>&1
        cp "$log" "$out/software-adapter.log"
        rm -rf "$tmp"
        exit 3
    fi
    say "only a software adapter while nvidia-smi -L lists a GPU; going on (CUMULEARN_ALLOW_SOFTWARE=1)"
fi
name="$(grep '^adapter: ' "$tmp/probe" | sed 's/^adapter: //; s/ (.*//' | tr '[:upper:]' '[:lower:]' | tr -cs 'a-z0-9' '-' | sed 's/^-*//; s/-*$//')"
name="${name:-unknown-gpu}"
csv="$out/$name.csv"
mv "$log" "$out/$name.log" && log="$out/$name.log"
say "adapter $name (VK_DRIVER_FILES=${VK_DRIVER_FILES:-unset} VK_ICD_FILENAMES=${VK_ICD_FILENAMES:-unset})"
if [ "${CUMULEARN_STOP_AFTER:-}" = adapter ]; then
    rm -rf "$tmp"
    exit 0
fi

# What this binary's `check` offers, read once and in full: `check --help | grep -q` would
# stop reading at the first match, and the binary, killed by SIGPIPE mid-write, fails the
# pipeline under pipefail, so that an option it has reads as missing.
check_help=$("$bin" check --help 2>/dev/null || true)
has_check() { case "$check_help" in *"$1"*) return 0 ;; *) return 1 ;; esac; }

# ---- 3. the compiler's statistics, right after the adapter: seconds, and what the driver
# says of the kernels holds even where a later phase fails ----
if has_check '--compiler'; then
    say "3. the compiler's statistics (check --compiler)"
    phase "$COMPILER" bash -c '"$0" check --compiler="$1" >"$2"' "$bin" "$tmp/compiler.csv" "$tmp/compiler.txt" || {
        rc=$?
        fail "check --compiler" $rc
    }
    cat "$tmp/compiler.txt" 2>/dev/null | tee -a "$log"
    { echo "--- the compiler's statistics as CSV"; cat "$tmp/compiler.csv" 2>/dev/null; } >>"$log"
else
    say "3. skipped: this binary's check has no --compiler"
fi

# The kernels: the adapter's default first, then the other.
if [ -n "${CUMULEARN_GPU_KERNELS:-}" ]; then
    default="${CUMULEARN_GPU_KERNELS%%,*}"
    other="$(echo "$CUMULEARN_GPU_KERNELS" | cut -s -d, -f2)"
else
    default="$(sed -n 's/^default kernel: //p' "$tmp/probe")"
    default="${default:-workgroup}"
    other=$([ "$default" = workgroup ] && echo invocation || echo workgroup)
fi
both="$default${other:+,$other}"
q=()
[ "$quick" = 1 ] && q=(--quick)
# size FULL QUICK: the full or the quick value.
size() { [ "$quick" = 1 ] && echo "$2" || echo "$1"; }

# The benchmarks, one CSV: the header once, then every row, rewritten as each phase ends.
merge_csv() {
    local first=1 f
    for f in "$tmp"/bench-*.csv; do
        [ -s "$f" ] || continue
        if [ $first = 1 ]; then cat "$f"; first=0; else tail -n +2 "$f"; fi
    done >"$csv"
}
peak=()
[ -n "${PEAK_GBPS:-}" ] && peak=(--peak-gbps "$PEAK_GBPS")
n_bench=0
headlines="$tmp/headlines"
: >"$headlines"
# headline CSV: a line per row of a bench CSV (backend, kernel, variant, worlds,
# world-steps/s), counted from the end, as the backend's name may hold commas.
headline() {
    awk -F, 'NR > 1 && NF >= 16 {
        b = $1; for (i = 2; i <= NF - 15; i++) b = b "," $i
        gsub(/"/, "", b)
        k = $(NF - 14); v = $(NF - 13)
        printf "headline: %s, %s kernel (%s), %s worlds: %.3f M world-steps/s\n", b, (k == "" ? "-" : k), (v == "" ? "-" : v), $(NF - 12), $(NF - 8) / 1e6
    }' "$1"
}
# bench LIMIT ARGS...: one bench phase into its own CSV, merged as it ends, its headline rows
# on stdout and in the log.
bench() {
    local limit=$1 rc
    shift
    n_bench=$((n_bench + 1))
    phase "$limit" "$bin" bench "$@" ${peak[@]+"${peak[@]}"} --out "$tmp/bench-$n_bench.csv" || { rc=$?; fail "bench $*" $rc; }
    merge_csv
    [ -s "$tmp/bench-$n_bench.csv" ] && headline "$tmp/bench-$n_bench.csv" | tee -a "$log" "$headlines"
}
check() {
    local limit=$1 rc
    shift
    phase "$limit" "$bin" check "$@" || { rc=$?; fail "check $*" $rc; }
}

# ---- 4. the throughput first: the default kernel at 16,384 and 65,536 worlds, the CPU ----
say "4. $default kernel at $(size 16,384 64) worlds"
bench "$GPU_16K" --backend gpu --gpu-kernel "$default" --worlds "$(size 16384 64)" --steps "$(size 20000000 3000)" --repeats "$(size 3 1)"
say "4. $default kernel at $(size 65,536 256) worlds"
bench "$GPU_65K" --backend gpu --gpu-kernel "$default" --worlds "$(size 65536 256)" --steps "$(size 40000000 3000)" --repeats "$(size 3 1)"
say "4. the CPU backend at $(size 4,096 64) worlds"
bench "$CPU" --backend cpu --worlds "$(size 4096 64)" --steps "$(size 8000000 3000)" --repeats "$(size 3 1)"

# ---- 5. the default kernel's check ----
say "5. cumulearn check, $default kernel"
check "$CHECK" ${q[@]+"${q[@]}"} --gpu-kernel "$default"
if has_check '--big'; then
    say "5. cumulearn check --big, $default kernel"
    check "$BIG" ${q[@]+"${q[@]}"} --big --gpu-kernel "$default"
else
    say "5. skipped check --big: this binary's check has no --big"
fi

# ---- 6. each variant on its own ----
# The first bench flag whose name holds "variant", and the values its help lists.
help="$("$bin" bench --help 2>/dev/null)"
flag="$(echo "$help" | grep -o -- '--[a-z0-9-]*variant[a-z0-9-]*' | head -n 1)"
values="$(echo "$help" | awk -v f="$flag" '!on && /^ *-/ { for (i = 1; i <= NF; i++) if ($i == f || index($i, f "=") == 1) on = 1; if (on) next }
    on && /^ *--?[a-zA-Z]/ { exit } on && /^ *- [a-z0-9-]+/ { sub(/^ *- /, ""); sub(/:.*/, ""); print }' | paste -sd, -)"
if [ -z "$flag" ]; then
    say "6. skipped: this binary's bench has no variant flag (bench --help names none)"
elif [ -z "$values" ]; then
    say "6. skipped: bench's $flag lists no values in bench --help"
else
    # Each variant is a shader of its own: compiled and timed in its own process, within its
    # own VARIANT s, so that one slow compilation costs that variant alone.
    for v in $(echo "$values" | tr ',' ' '); do
        say "6. $default kernel, $flag $v at $(size 16,384 64) worlds"
        bench "$VARIANT" --backend gpu --gpu-kernel "$default" "$flag" "$v" --worlds "$(size 16384 64)" --steps "$(size 20000000 1000)" --repeats "$(size 3 1)"
    done
fi

# ---- 7. the other kernel ----
if [ -n "$other" ]; then
    say "7. cumulearn check, $other kernel"
    check "$OTHER_CHECK" ${q[@]+"${q[@]}"} --gpu-kernel "$other"
fi
say "7. $both kernel, latency at 30 worlds"
bench "$LATENCY" --backend gpu --gpu-kernel "$both" --worlds 30 --steps "$(size 150000 1000)" --repeats "$(size 3 1)"
say "7. $both kernel, throughput at $(size '1,024 to 65,536' 96) worlds"
bench "$LADDER" --backend gpu --gpu-kernel "$both" --worlds "$(size 1024,4096,16384,65536 96)" --steps "$(size 8000000 3000)" --repeats "$(size 3 1)"

# ---- 8. arithmetic probes: a second at most, so they keep their own 15 s ----
if has_check '--probes'; then
    say "8. arithmetic probes"
    timeout --kill-after=2 "$PROBES" "$bin" check --probes >>"$log" 2>&1 || { rc=$?; fail "check --probes" $rc; }
else
    say "8. skipped: this binary has no arithmetic probes (check --help names no --probes)"
fi

# ---- 9. clocks and throttle reasons after the benchmarks ----
say "9. clocks and throttle reasons"
if command -v nvidia-smi >/dev/null; then
    {
        timeout $((CLOCKS / 2)) nvidia-smi --query-gpu=clocks.sm,clocks.mem,clocks.max.sm,clocks.max.mem,temperature.gpu,power.draw,clocks_throttle_reasons.active,clocks_throttle_reasons.hw_slowdown,clocks_throttle_reasons.sw_thermal_slowdown,clocks_throttle_reasons.sw_power_cap --format=csv
        timeout $((CLOCKS / 2)) nvidia-smi -q -d CLOCK,PERFORMANCE
    } >>"$log" 2>&1
else
    echo "no nvidia-smi" >>"$log"
fi

# The headlines again, where a reader of stdout looks last, with the GPU's best throughput at
# the first size over the CPU's.
say "headlines"
tee -a "$log" <"$headlines"
awk -v n="$(size 16384 64)" '/^headline: / {
        r = $0; sub(/ M world-steps\/s$/, "", r); sub(/.*: /, "", r)
        if (index($0, ", - kernel (-), ")) cpu = r + 0
        else if (index($0, ", " n " worlds:") && r + 0 > gpu) gpu = r + 0
    }
    END { if (cpu > 0 && gpu > 0) printf "headline: the GPU at %s worlds over the CPU: %.2fx\n", n, gpu / cpu }' "$headlines" | tee -a "$log"
rows=$(($(wc -l <"$csv" 2>/dev/null || echo 1) - 1))
say "done: $((rows > 0 ? rows : 0)) rows in $csv; $([ $failed = 0 ] && echo 'every phase passed' || echo 'a phase FAILED')"
rm -rf "$tmp"
exit $failed
