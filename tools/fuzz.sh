#!/usr/bin/env bash
# Fuzzes every parser truss reads user files with (fuzz/fuzz_targets/), each for SECONDS, with corpora
# seeded from real files: a small simulated run (camera.yaml, frames.csv, ground truth, a count, its
# detections), the shared data's OpenCV camera files, YOLO labels, photos and rosbag2 MCAP files, and the
# PLY and recording fixtures.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]      (default 90 s; all targets)
#
# Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Prints one row per target:
# seconds, executions, crashes (files under fuzz/artifacts/TARGET/). A crash is a file to turn into a
# regression test; the script exits non-zero when any target has one.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-90}
shift || true
TARGETS=("$@")
[ ${#TARGETS[@]} -gt 0 ] || TARGETS=(camera_file frames_csv csv_files settings yolo_labels ply image recording)
DATA=${TRUSS_DATA:-../shared/data}
export CARGO_TARGET_DIR=${FUZZ_TARGET_DIR:-$PWD/fuzz/target}
TRUSS=${TRUSS:-target/debug/truss}
[ -x "$TRUSS" ] || cargo build -q -p truss-cli
SCRATCH=$(mktemp -d)
trap 'rm -rf "$SCRATCH"' EXIT

# 1. Seeds.
"$TRUSS" sim --seed 1 --length-m 0.2 --width 160 --height 90 --out "$SCRATCH/run" >/dev/null
"$TRUSS" count "$SCRATCH/run" --out "$SCRATCH/count" --detector oracle --json >/dev/null
seed() { mkdir -p "fuzz/corpus/$1"; cp "$2" "fuzz/corpus/$1/$(basename "$2")"; }
seed_prefixed() { mkdir -p "fuzz/corpus/csv_files"; { printf "\\x$(printf %02x "$1")"; cat "$2"; } >"fuzz/corpus/csv_files/$1-$(basename "$2")"; }
seed camera_file "$SCRATCH/run/camera.yaml"
for f in "$DATA"/opencv-chessboard/*.yml; do [ -f "$f" ] && seed camera_file "$f"; done
seed frames_csv "$SCRATCH/run/frames.csv"
{ echo "frame,class,score,x1,y1,x2,y2"; awk -F, 'NR>1 && NR<40 {print $1","$2",0.9,"$5","$6","$7","$8}' "$SCRATCH/run/gt/boxes.csv"; } >"$SCRATCH/detections.csv"
seed_prefixed 0 "$SCRATCH/detections.csv"
seed_prefixed 1 "$SCRATCH/run/gt/trusses_mot.txt"
seed_prefixed 2 "$SCRATCH/run/gt/trusses.csv"
seed_prefixed 3 "$SCRATCH/run/gt/fruits.csv"
seed_prefixed 4 "$SCRATCH/run/gt/poses.csv"
seed_prefixed 5 "$SCRATCH/count/tuples.csv"
seed_prefixed 6 "$SCRATCH/count/fruits.csv"
mkdir -p fuzz/corpus/settings
printf 'iou_threshold: 0.5\nmax_depth_m: 0.9\nk_range: [0.4, 1.2]\nassignment: greedy\n' >fuzz/corpus/settings/count.yaml
printf 'oracle:miss=0.05,fp=0.03,jitter=0.05' >fuzz/corpus/settings/oracle
printf 'color:max_depth=0.9' >fuzz/corpus/settings/color
for f in $(ls "$DATA"/tomato-plant-factory/labels_yolo/*.txt 2>/dev/null | head -n 8); do seed yolo_labels "$f"; done
for f in crates/truss-io/tests/fixtures/ply/*.ply; do seed ply "$f"; done
for f in "$DATA"/tomatopgt-clouds/*.ply; do
    [ -f "$f" ] && head -c 4096 "$f" >"fuzz/corpus/ply/head-$(basename "$f")"
done
seed image "$SCRATCH/run/rgb/000000.png"
seed image "$SCRATCH/run/depth/000000.png"
if [ -f "$DATA/opencv-chessboard/left01.jpg" ]; then seed image "$DATA/opencv-chessboard/left01.jpg"; fi

mkdir -p fuzz/corpus/recording
for f in "$DATA"/ros2-bags/*/*.mcap crates/truss-ros/tests/fixtures/recordings/*.mcap; do
    [ -f "$f" ] && { printf '\x00'; cat "$f"; } >"fuzz/corpus/recording/$(basename "$(dirname "$f")")-$(basename "$f")"
done
for f in crates/truss-ros/tests/fixtures/recordings/*.bag; do
    [ -f "$f" ] && { printf '\x01'; cat "$f"; } >"fuzz/corpus/recording/$(basename "$f")"
done

# 2. Build, then run each target for its time (one job, one worker: this machine has 2 cores).
cargo +nightly fuzz build -O "${TARGETS[@]:0:1}" >/dev/null 2>&1 || true
printf '| target | seconds | executions | crashes |\n|---|---:|---:|---:|\n'
status=0
for t in "${TARGETS[@]}"; do
    mkdir -p "fuzz/artifacts/$t"
    max_len=4096
    case "$t" in image) max_len=65536 ;; recording) max_len=262144 ;; esac
    log="$SCRATCH/$t.log"
    cargo +nightly fuzz run -O "$t" "fuzz/corpus/$t" -- -max_total_time="$SECONDS_PER_TARGET" \
        -max_len="$max_len" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 >"$log" 2>&1 || true
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -n 1)
    crashes=$(find "fuzz/artifacts/$t" -type f \( -name 'crash-*' -o -name 'oom-*' -o -name 'timeout-*' \) | wc -l)
    printf '| %s | %s | %s | %s |\n' "$t" "$SECONDS_PER_TARGET" "${execs:-?}" "$crashes"
    if [ "$crashes" -gt 0 ]; then
        status=1
        grep -m 3 -E 'panicked|ERROR|SUMMARY' "$log" >&2 || true
    fi
done
exit $status
