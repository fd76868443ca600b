#!/bin/bash
# The training pool and validation sets of configs/train/clutter_cpu.yaml (issue 28):
#   bash scripts/make_clutter_pool.sh POOL VAL
# POOL gets five renders (seeds 3100-3499, which no benchmark uses) below it, VAL the two
# validation sets of benchmarks/shipped/SHIP_RULE_2026-12-22.md. A render that finished is kept
# (a .done marker), so the script resumes after a kill.
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: bash scripts/make_clutter_pool.sh POOL VAL" >&2; exit 2; }
POOL=$1 VAL=$2
cd "$(dirname "$0")/.."
export PYOPENGL_PLATFORM=egl
CLUTTER=configs/datagen/clutter.yaml
render() {
    local out=$1; shift
    [ -f "$out/.done" ] && return
    rm -rf "$out"
    datagen render --out "$out" --quiet --size 640x480 "$@"
    touch "$out/.done"
}
render "$VAL/val_default" --scenes 50 --views-per-scene 2 --seed 2000
render "$VAL/val_clutter" --scenes 100 --views-per-scene 1 --seed 2100 --config $CLUTTER
render "$POOL/clutter_camera" --scenes 400 --views-per-scene 2 --seed 3100 --config $CLUTTER
render "$POOL/clutter_fx400" --scenes 100 --views-per-scene 2 --seed 3200 --config $CLUTTER camera.intrinsics=400,400,319.5,239.5
render "$POOL/default_camera" --scenes 200 --views-per-scene 2 --seed 3300
render "$POOL/default_fx430" --scenes 60 --views-per-scene 2 --seed 3350 camera.intrinsics=430,430,319.5,239.5
FRAMES=$POOL.frames
if [ ! -f "$FRAMES/.done" ]; then
    rm -rf "$FRAMES"
    python -c "import sys; from datagen.testing.sensor_frames import write_sensor_frames; from nocs.cameras import CAMERA; write_sensor_frames(sys.argv[1], 60, CAMERA, seed=3450, captures=3)" "$FRAMES"
    touch "$FRAMES/.done"
fi
render "$POOL/clutter_frames" --scenes 150 --views-per-scene 2 --seed 3400 --config $CLUTTER --backgrounds "$FRAMES" backgrounds.photos=null
