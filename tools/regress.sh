#!/usr/bin/env bash
# Records the outputs a refactoring must not change, so two builds can be compared with `diff -r`:
#   tools/regress.sh OUT [TRUSS]      (TRUSS: the binary, default target/debug/truss)
#   diff -r OUT_BEFORE OUT_AFTER
# Timings (frames/s, microseconds) are stripped; everything else must match byte for byte.
# Uses ../shared/data (or $TRUSS_DATA) for the stereo and calibration pairs; skips them when absent.
set -euo pipefail
OUT=${1:?usage: tools/regress.sh OUT [TRUSS]}
T=${2:-target/debug/truss}
DATA=${TRUSS_DATA:-$(cd "$(dirname "$0")/.." && pwd)/../shared/data}
rm -rf "$OUT" && mkdir -p "$OUT"
R="${TMPDIR:-/tmp}/truss-regress-scratch"; rm -rf "$R"
strip_timing() { sed -E 's/"[a-z_]*(fps|_us|_us_per_frame|_ms|seconds)[a-z_]*": [0-9.e+-]+/"\1": T/g'; }

"$T" sim --seed 5 --length-m 1.6 --width 640 --height 360 --out "$R/run" > /dev/null
(cd "$R/run" && find . -type f | sort | xargs sha256sum) > "$OUT/sim.sha256"
printf 'iou_threshold: 0.4\nfruit_min_views: 3\n' > "$R/settings.yaml"
for d in yolo oracle color "oracle:miss=0.1,seed=3"; do
    name=${d//[:=,]/_}
    "$T" count "$R/run" --out "$R/count-$name" --detector "$d" --json | strip_timing > "$OUT/count-$name.json"
    for f in tuples.csv fruits.csv tracks_mot.txt; do cp "$R/count-$name/$f" "$OUT/count-$name.$f"; done
    "$T" eval "$R/run" "$R/count-$name" --json > "$OUT/eval-$name.json"
    "$T" eval "$R/run" "$R/count-$name" > "$OUT/eval-$name.md"
done
"$T" count "$R/run" --out "$R/count-paper" --detector oracle --paper --json | strip_timing > "$OUT/count-paper.json"
"$T" count "$R/run" --out "$R/count-cfg" --detector oracle --config "$R/settings.yaml" --json | strip_timing > "$OUT/count-cfg.json"
for f in tuples.csv fruits.csv tracks_mot.txt; do
    cp "$R/count-paper/$f" "$OUT/count-paper.$f"; cp "$R/count-cfg/$f" "$OUT/count-cfg.$f"
done
"$T" detect "$R/run" --out "$R/det" > /dev/null
cp "$R/det/detections.csv" "$OUT/detect-run.csv"
"$T" count "$R/run" --out "$R/count-file" --detector "file:$R/det/detections.csv" --json | strip_timing > "$OUT/count-file.json"
cp "$R/count-file/tuples.csv" "$OUT/count-file.tuples.csv"
"$T" eval "$R/run" "$R/count-file" --detections "$R/det/detections.csv" --json > "$OUT/eval-split.json"
"$T" show "$R/run" --frame 20 --out "$OUT/show.png" --count "$R/count-yolo" > /dev/null
"$T" bench compare "$R/run" --detector oracle --json | strip_timing > "$OUT/compare.json"
if [ -d "$DATA/tomato-plant-factory/images" ]; then
    mkdir -p "$R/photos"
    for f in $(ls "$DATA/tomato-plant-factory/images" | head -3); do cp "$DATA/tomato-plant-factory/images/$f" "$R/photos/"; done
    "$T" detect "$R/photos" --out "$R/det-photos" > /dev/null
    cp "$R/det-photos/detections.csv" "$OUT/detect-photos.csv"
fi
if [ -d "$DATA/opencv-chessboard" ]; then
    C="$DATA/opencv-chessboard"
    "$T" calib --board 9x6 --square-m 0.025 --json --out "$R/cam.yaml" --left "$C/left*.jpg" --right "$C/right*.jpg" > "$OUT/calib.json"
    cp "$R/cam.yaml" "$OUT/calib.cam.yaml"
    "$T" stereo "$C/left03.jpg" "$C/right03.jpg" --camera "$R/cam.yaml" --out "$R/stereo-c" \
        --min-disparity 96 --num-disparities 112 --mode sgbm > /dev/null
    (cd "$R/stereo-c" && find . -type f | sort | xargs sha256sum) > "$OUT/stereo-chessboard.sha256"
fi
rm -rf "$R"
echo "recorded $(ls "$OUT" | wc -l) outputs in $OUT"
