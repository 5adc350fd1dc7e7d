#!/usr/bin/env bash
# Bakes the same scenes with fixed seeds on both backends with two builds of
# bundlebake, and compares every written EXR byte for byte: the proof that a
# refactor changed no result.
#
#   scripts/compare-revisions.sh BASE_REV            # BASE_REV against the working tree
#   scripts/compare-revisions.sh BASE_REV HEAD_BIN   # against an already built binary
#
# BASE_REV is built in a git worktree under target/compare/ (its own target
# directory, so later runs are incremental). The scenes are the bundled
# Cornell box and the analytic scenes of assets/analytic/ (furnace, sun,
# point and spot lights), baked with bounces, direct light, a volume, a
# 1 MiB fragment pool that forces overflow retries, and --split-direct.
# The EXR writer compresses blocks in parallel, so two files with the same
# pixels may store their blocks in another order: files are compared by
# their decoded channels, bit for bit (Python's OpenEXR, installed into a
# virtual environment under target/compare/ on first use).
# Exit status 0 only if every channel of every file is identical.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
base_rev=${1:?usage: scripts/compare-revisions.sh BASE_REV [HEAD_BIN]}
work=$root/target/compare
mkdir -p "$work"

if [ ! -x "$work/venv/bin/python" ]; then
  python3 -m venv "$work/venv"
  "$work/venv/bin/pip" install --quiet OpenEXR
fi
same_pixels() {
  "$work/venv/bin/python" - "$1" "$2" <<'PY'
import sys, OpenEXR
def channels(path):
    with OpenEXR.File(path) as f:
        return [(i, n, c.pixels.tobytes()) for i, p in enumerate(f.parts) for n, c in sorted(p.channels.items())]
sys.exit(0 if channels(sys.argv[1]) == channels(sys.argv[2]) else 1)
PY
}

if [ ! -d "$work/base" ]; then
  git worktree add --detach "$work/base" "$base_rev" >/dev/null
fi
git -C "$work/base" checkout --quiet --detach "$base_rev"
CARGO_TARGET_DIR=$work/target cargo build --release --quiet --manifest-path "$work/base/Cargo.toml"
base_bin=$work/target/release/bundlebake

if [ $# -ge 2 ]; then
  head_bin=$2
else
  cargo build --release --quiet
  head_bin=$root/target/release/bundlebake
fi

cornell=assets/cornell-box/cornellBox-2.80-Eevee-gltf.gltf
a=assets/analytic
common=(--quiet --seed 7 --bundle-resolution 128 --directions-per-submit 8)
# name|scene|arguments
cases=(
  "cornell-vulkan|$cornell|--directions 48 --bounces 2 --texels-per-meter 8"
  "cornell-cpu|$cornell|--backend cpu --directions 16 --bounces 2 --texels-per-meter 8"
  "cornell-volume-retries|$cornell|--directions 24 --bounces 1 --texels-per-meter 6 --fragment-pool-mib 1 --volume=-0.9,0.1,-0.9:0.9,1.9,0.9 --probe-counts 3"
  "furnace-vulkan|$a/furnace.gltf|--directions 48 --bounces 3 --resolution 16"
  "furnace-cpu|$a/furnace.gltf|--backend cpu --directions 16 --bounces 3 --resolution 16"
  "sun-vulkan|$a/sun.gltf|--directions 32 --bounces 1 --resolution 32 --sky 0.2 --sun 0.5,-0.866,0:3,3,3 --split-direct"
  "sun-disc-vulkan|$a/sun.gltf|--directions 16 --bounces 0 --resolution 32 --sun 0.3,-0.9,0.2:2,2,2 --sun-angle 4 --sun-samples 4 --tiles 2"
  "sun-cpu|$a/sun.gltf|--backend cpu --directions 16 --bounces 1 --resolution 32 --sky 0.2 --sun 0.5,-0.866,0:3,3,3 --split-direct"
  "point-vulkan|$a/point.gltf|--directions 16 --bounces 1 --resolution 32 --split-direct"
  "point-cpu|$a/point.gltf|--backend cpu --directions 16 --bounces 1 --resolution 32 --split-direct"
  "spot-vulkan|$a/spot.gltf|--directions 16 --bounces 1 --resolution 32 --volume=-1,0.1,-1:1,1,1 --probe-counts 2"
  "spot-cpu|$a/spot.gltf|--backend cpu --directions 16 --bounces 1 --resolution 32"
)

files=0
different=0
for case in "${cases[@]}"; do
  IFS='|' read -r name scene arguments <<<"$case"
  read -r -a args <<<"$arguments"
  for side in base head; do
    bin=$base_bin
    [ "$side" = head ] && bin=$head_bin
    rm -rf "$work/out/$side/$name"
    "$bin" bake "$scene" --out "$work/out/$side/$name" "${common[@]}" "${args[@]}"
  done
  for exr in "$work/out/base/$name"/*.exr; do
    files=$((files + 1))
    other=$work/out/head/$name/$(basename "$exr")
    if ! cmp -s "$exr" "$other" && ! same_pixels "$exr" "$other"; then
      echo "DIFFERENT: $name/$(basename "$exr")"
      different=$((different + 1))
    fi
  done
  echo "$name: $(ls "$work/out/base/$name"/*.exr | wc -l) EXR file(s) compared"
done
echo "$files EXR files from ${#cases[@]} bakes, $different different ($base_rev against $head_bin)"
[ "$different" -eq 0 ]
