#!/usr/bin/env bash
# The mean detection score a confirmed track needs for its boxes to be reported (`min_track_score`), with
# the bundled model as `truss count --detector yolo` decodes it. Counts tuning rows (row-short, 2% odometry
# noise; seeds 7-24 by default, none of them an evaluation row 1-6 or a training seed) with each value and
# prints one Markdown row per value: mean MOTA, trusses counted of the ground truth, mean truss ACC, and MOTA
# per row. Detections are made once per row (`truss detect`, the thresholds of `--detector yolo`).
#
#   tools/sweep_track_score.sh                      # values 0 0.55 0.6 0.62 0.65, seeds 7-24
#   SEEDS="16 17 18" VALUES="0 0.6" tools/sweep_track_score.sh
#
# Needs: a release build (cargo build --release -p truss-cli) and python3 (for reading the JSON only).
set -euo pipefail
cd "$(dirname "$0")/.."
TRUSS=${TRUSS:-target/release/truss}
WORK=${WORK:-target/sweep-track-score}
VALUES=${VALUES:-0 0.55 0.6 0.62 0.65}
SEEDS=${SEEDS:-$(seq -s ' ' 7 24)}
mkdir -p "$WORK"
# shellcheck source=tools/tuning_rows.sh
source tools/tuning_rows.sh
for s in $SEEDS; do
    tuning_row "$s" "$WORK/run-$s"
    if [ ! -f "$WORK/det-$s/detections.csv" ]; then
        # The decoding of `--detector yolo`: trusses >= 0.45 (the decoder's conf), plain NMS, fruit >= 0.6.
        "$TRUSS" detect "$WORK/run-$s" --out "$WORK/det-$s/raw" --conf 0.45 \
            --annotate-every 1000000 > /dev/null
        awk -F, 'NR == 1 || $2 == "truss" || $3 >= 0.6' "$WORK/det-$s/raw/detections.csv" > "$WORK/det-$s/detections.csv"
    fi
done
echo "| min_track_score | MOTA mean | trusses (GT) | truss ACC mean | per row: MOTA |"
echo "|---:|---:|---:|---:|---|"
for v in $VALUES; do
    printf 'min_track_score: %s\n' "$v" > "$WORK/settings-$v.yaml"
    for s in $SEEDS; do
        out="$WORK/$v/$s"
        "$TRUSS" count "$WORK/run-$s" --out "$out" --detector "file:$WORK/det-$s/detections.csv" \
            --config "$WORK/settings-$v.yaml" > /dev/null
        "$TRUSS" eval "$WORK/run-$s" "$out" --json > "$out/eval.json"
    done
    python3 - "$WORK/$v" "$v" $SEEDS <<'PY'
import json, sys
base, v, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
d = [json.load(open(f"{base}/{s}/eval.json")) for s in seeds]
mota = sum(x["mota"] for x in d) / len(d)
acc = sum(x["truss_acc"] for x in d) / len(d)
per = ", ".join(f"{x['mota']:.3f}" for x in d)
print(f"| {v} | {mota:.3f} | {sum(x['trusses'] for x in d)} ({sum(x['gt_trusses'] for x in d)}) | {100 * acc:.1f}% | {per} |")
PY
done
