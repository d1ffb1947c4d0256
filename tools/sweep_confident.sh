#!/usr/bin/env bash
# How the bundled model's truss boxes are decoded for counting: plain NMS at 0.45, or boxes scoring SCORE or
# more kept up to IoU 0.65 (`truss detect --confident-iou truss=SCORE:0.65`, what `truss count` did with
# COUNT_CONFIDENT_TRUSS on the previous simulator; it now decodes with plain NMS, docs/benchmarks.md). Counts nine tuning rows (row-short, seeds 7-15, 2% odometry noise; not the
# evaluation rows 1-6) with each setting and prints one Markdown row per setting: MOTA and trusses counted
# of the ground truth per row, and over all rows.
#
#   tools/sweep_confident.sh                    # scores 0.6 0.62 0.65 0.7 and plain NMS
#   SCORES="0.65" tools/sweep_confident.sh
#
# Needs: a release build (cargo build --release -p truss-cli) and python3 (for reading the JSON only).
set -euo pipefail
cd "$(dirname "$0")/.."
TRUSS=${TRUSS:-target/release/truss}
WORK=${WORK:-target/sweep-confident}
SCORES=${SCORES:-0.6 0.62 0.65 0.7 plain}
SEEDS=${SEEDS:-7 8 9 10 11 12 13 14 15}
mkdir -p "$WORK"
# shellcheck source=tools/tuning_rows.sh
source tools/tuning_rows.sh
for s in $SEEDS; do
    tuning_row "$s" "$WORK/run-$s"
done
echo "| truss decoding | MOTA mean | trusses (GT) | per row: MOTA / trusses of GT |"
echo "|---|---:|---:|---|"
for score in $SCORES; do
    flags=()
    [ "$score" != plain ] && flags=(--confident-iou "truss=$score:0.65")
    for s in $SEEDS; do
        out="$WORK/$score/$s"
        # The thresholds of `--detector yolo`: trusses >= 0.45 (the decoder's conf), fruit >= 0.6.
        "$TRUSS" detect "$WORK/run-$s" --out "$out/det" --conf 0.45 "${flags[@]}" --annotate-every 1000000 > /dev/null
        awk -F, 'NR == 1 || $2 == "truss" || $3 >= 0.6' "$out/det/detections.csv" > "$out/detections.csv"
        "$TRUSS" count "$WORK/run-$s" --out "$out/count" --detector "file:$out/detections.csv" > /dev/null
        "$TRUSS" eval "$WORK/run-$s" "$out/count" --json > "$out/eval.json"
    done
    python3 - "$WORK/$score" "$score" $SEEDS <<'PY'
import json, sys
base, score, seeds = sys.argv[1], sys.argv[2], sys.argv[3:]
d = [json.load(open(f"{base}/{s}/eval.json")) for s in seeds]
name = "plain NMS 0.45" if score == "plain" else f"score >= {score} up to IoU 0.65"
per = ", ".join(f"{x['mota']:.3f} / {x['trusses']} of {x['gt_trusses']}" for x in d)
mota = sum(x["mota"] for x in d) / len(d)
print(f"| {name} | {mota:.3f} | {sum(x['trusses'] for x in d)} ({sum(x['gt_trusses'] for x in d)}) | {per} |")
PY
done
