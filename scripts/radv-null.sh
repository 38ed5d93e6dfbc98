#!/usr/bin/env bash
# Sets up RADV's null device on Debian 12 (bookworm), for `cumulearn check --compiler` on a
# machine without an AMD GPU: Mesa's RADV driver, when RADV_FORCE_FAMILY names a GPU family,
# opens a device with no hardware and compiles with ACO, AMD's production shader compiler.
#   eval "$(scripts/radv-null.sh [DIR])"     # DIR default: ${XDG_CACHE_HOME:-~/.cache}/radv-null
# Debian 12's own Mesa 22.3 lists the null device but cannot open it, so Mesa 25.0.7 from the
# bookworm-backports suite is downloaded and unpacked privately with dpkg -x (the system's Mesa
# is untouched): the suite is added to the Suites line of the existing Debian entry of
# /etc/apt/sources.list.d/debian.sources for the download (no new source), and the file is
# restored afterwards. The versions and each .deb's sha256 are pinned below; a mismatch stops.
# When that version leaves the archive (backports keeps only the newest), apt-get download
# fails: the script then takes the same files from snapshot.debian.org (SNAPSHOT below), and
# stops with an error naming the file when that fails too. Prints the environment to export,
# with RADV_FORCE_FAMILY=navi21 (RDNA2; navi31 is RDNA3). Idempotent; needs root for apt-get.
set -euo pipefail
dir="${1:-${XDG_CACHE_HOME:-$HOME/.cache}/radv-null}"
mesa=25.0.7-2~bpo12+1
drm=2.4.123-1~bpo12+1
# A snapshot.debian.org time at which bookworm-backports held these versions.
SNAPSHOT=20250520T000000Z
debs=(
    "mesa-vulkan-drivers_${mesa}_amd64.deb 3899f1800424c60a05df5d6913076a526ca8fdbabec43672cd397563d1ca3263 mesa"
    "libdrm-amdgpu1_${drm}_amd64.deb 334e2ae389af0e9cb607c2ccfbbf7ae9feb34131ff998550baeffeeae6cda296 libdrm"
    "libdrm2_${drm}_amd64.deb 9cc2f341964286295124a32d3625edb76730500625e54a1e682761f883064d7b libdrm"
)
lib="$dir/root/usr/lib/x86_64-linux-gnu"
if [ ! -f "$dir/radv.json" ] || [ ! -f "$dir/lvp.json" ]; then
    mkdir -p "$dir/debs"
    missing=()
    for d in "${debs[@]}"; do
        read -r file _ _ <<<"$d"
        [ -f "$dir/debs/$file" ] || missing+=("$d")
    done
    if [ ${#missing[@]} -gt 0 ]; then
        src=/etc/apt/sources.list.d/debian.sources
        cp "$src" "$dir/sources.bak"
        restore() { cp "$dir/sources.bak" "$src" && apt-get update -qq >/dev/null 2>&1 || true; }
        trap restore EXIT
        sed -i '0,/^Suites: bookworm bookworm-updates$/s//Suites: bookworm bookworm-updates bookworm-backports/' "$src"
        grep -q 'bookworm-backports' "$src" || {
            echo "error: $src has no 'Suites: bookworm bookworm-updates' line to add bookworm-backports to" >&2
            exit 1
        }
        apt-get update -qq >/dev/null
        for d in "${missing[@]}"; do
            read -r file _ _ <<<"$d"
            pkg="${file%%_*}" ver="${file#*_}" ver="${ver%_amd64.deb}"
            if ! (cd "$dir/debs" && apt-get download -qq "$pkg=$ver" >/dev/null 2>&1); then
                pool=$([ "${pkg#libdrm}" != "$pkg" ] && echo main/libd/libdrm || echo main/m/mesa)
                url="https://snapshot.debian.org/archive/debian/$SNAPSHOT/pool/$pool/${file//\~/%7E}"
                echo "$pkg $ver is no longer in bookworm-backports; taking it from $url" >&2
                curl -fsSL -o "$dir/debs/$file" "$url" || {
                    echo "error: cannot download $file from bookworm-backports nor $url; update the versions and sha256 in $0" >&2
                    exit 1
                }
            fi
        done
        restore
        trap - EXIT
    fi
    for d in "${debs[@]}"; do
        read -r file sum _ <<<"$d"
        echo "$sum  $dir/debs/$file" | sha256sum -c --quiet - || {
            echo "error: $dir/debs/$file is not the pinned one (sha256 $sum); remove it and run again" >&2
            exit 1
        }
        dpkg -x "$dir/debs/$file" "$dir/root"
    done
    # The ICD jsons name their library by file name; the private copy needs its path.
    for icd in radeon lvp; do
        sed "s#\"libvulkan_$icd.so\"#\"$lib/libvulkan_$icd.so\"#" \
            "$dir/root/usr/share/vulkan/icd.d/${icd}_icd.json" >"$dir/${icd/radeon/radv}.json"
    done
fi
mkdir -p "$dir/runtime" && chmod 700 "$dir/runtime"
echo "export XDG_RUNTIME_DIR=$dir/runtime LD_LIBRARY_PATH=$lib VK_ICD_FILENAMES=$dir/radv.json RADV_FORCE_FAMILY=navi21"
