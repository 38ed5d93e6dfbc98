#!/usr/bin/env bash
# Builds the bundle for a bare GPU machine (no Rust, no network, maybe no Vulkan loader):
#   scripts/gpu-bundle.sh DIR
# DIR then holds, in at most 8 MB:
#   cumulearn.gz   the binary of the `dist` profile (release without debug info, stripped),
#                  gzipped: stripped it is about 13.7 MB, gzipped about 5.7 MB
#   *.deb          the Vulkan loader's Debian packages (apt-get download libvulkan1), which
#                  run.sh unpacks with dpkg -x into /tmp when the machine has no libvulkan.so.1
#   run.sh         the run: `DIR/run.sh OUTDIR [--quick]` (scripts/bundle/run.sh)
#   MANIFEST       the commit, the files' sizes and sha256, run.sh's time limits
# CUMULEARN_BIN=PATH takes an already built binary instead of building one (it is stripped
# here); CUMULEARN_DEBS=DIR takes the .deb files from DIR instead of apt-get download.
set -euo pipefail
dir="${1:?usage: scripts/gpu-bundle.sh DIR}"
root="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
bin="${CUMULEARN_BIN:-}"
if [ -z "$bin" ]; then
    (cd "$root" && cargo build --profile dist --bin cumulearn)
    bin="$root/target/dist/cumulearn"
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# The dist profile strips already; a given binary may carry debug info.
if command -v strip >/dev/null; then strip -o "$tmp/cumulearn" "$bin"; else cp "$bin" "$tmp/cumulearn"; fi
gzip -9 -n -c "$tmp/cumulearn" >"$dir/cumulearn.gz"
rm -f "$dir"/*.deb
if [ -n "${CUMULEARN_DEBS:-}" ]; then
    cp "$CUMULEARN_DEBS"/*.deb "$dir/"
else
    # libvulkan1 depends on libc6 alone, which every target has.
    (cd "$dir" && apt-get download libvulkan1)
fi
install -m 0755 "$root/scripts/bundle/run.sh" "$dir/run.sh"
{
    echo "commit $(git -C "$root" rev-parse HEAD 2>/dev/null || echo unknown)$(git -C "$root" diff --quiet HEAD 2>/dev/null || echo ' (with uncommitted changes)')"
    echo "binary $(stat -c %s "$tmp/cumulearn") bytes, glibc $(objdump -T "$tmp/cumulearn" 2>/dev/null | grep -o 'GLIBC_[0-9.]*' | sort -uV | tail -n 1) at least"
    (cd "$dir" && sha256sum cumulearn.gz ./*.deb run.sh)
    bash "$dir/run.sh" --limits
} >"$dir/MANIFEST"
size=$(du -sb "$dir" | cut -f1)
echo "$dir: $size bytes"
if [ "$size" -gt 8000000 ]; then
    echo "error: the bundle is over 8 MB" >&2
    exit 1
fi
