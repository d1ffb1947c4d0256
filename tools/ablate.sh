#!/usr/bin/env bash
# Ablation of truss's counting settings on simulated rows: the paper-faithful settings, truss's defaults,
# and one change at a time. Prints a Markdown table of `truss eval --json` figures averaged over the runs.
#
#   tools/ablate.sh                       # three row-short runs (seeds 1-3, morning/noon/evening, 2% odometry noise)
#   PRESET=row-full tools/ablate.sh       # the issue's bar: three 60 m rows
#   DETECTOR=oracle:miss=0,fp=0,jitter=0 tools/ablate.sh
#   ONLY='paper|truss default' tools/ablate.sh   # only the variants whose name matches (grep -E)
#
# Needs: a release build (cargo build --release -p truss-cli) and python3 (for averaging the JSON only).
set -euo pipefail
cd "$(dirname "$0")/.."
TRUSS=${TRUSS:-target/release/truss}
PRESET=${PRESET:-row-short}
DETECTOR=${DETECTOR:-oracle:miss=0.05,fp=0.03}
WORK=${WORK:-target/ablate-$PRESET}
mkdir -p "$WORK"
runs=("1 morning" "2 noon" "3 evening")
for r in "${runs[@]}"; do
    set -- $r
    if [ ! -f "$WORK/run-$1/.complete" ]; then
        "$TRUSS" sim --preset "$PRESET" --seed "$1" --lighting "$2" --odometry-noise 0.02 --out "$WORK/run-$1" > /dev/null
        touch "$WORK/run-$1/.complete"
    fi
done
variants=(
    "paper|--paper|{}"
    "paper with IoU 0.5 and min_hits 5|--paper|{iou_threshold: 0.5, min_hits: 5}"
    "truss default||{}"
    "  greedy assignment (paper)||{assignment: greedy}"
    "  no cascade (all tracks at once)||{confirmed_first: false}"
    "  no fruit-size check on truss depth||{fruit_size_ratio: ~}"
    "  depth for nested trusses (before the sim fix)||{nested_truss_depth: true}"
    "  equal-cover fruit counted in the larger truss (paper)||{count_ties_to_smaller: false}"
    "  fruit seen twice count||{fruit_min_views: 2}"
    "  fruit seen three times count (before the sim's no-interpenetration fix)||{fruit_min_views: 3}"
    "  every confirmed track counts (paper)||{min_truss_fruits: 0}"
    "  one fruit makes a truss||{min_truss_fruits: 1}"
    "  iou 0.3||{iou_threshold: 0.3}"
    "  iou 0.7 (paper)||{iou_threshold: 0.7}"
    "  min_hits 1 (paper)||{min_hits: 1}"
    "  coasting 8 frames||{coast_frames: 8}"
    "  coasting across the border||{coast_inside_only: false}"
    "  every early box reported||{backfill_score: 0}"
    "  no odometry correction (paper)||{odometry_correction: false}"
    "  fruit paired by closeness alone||{fruit_recent_first: false}"
    "  best-view fruit (paper)||{fruit_count: best_view}"
    "  no depth consistency||{depth_consistency_m: ~}"
    "  no parallax gate||{parallax_gate: false}"
    "  post-processing on (paper)||{edge_compensation: true, occlusion_compensation: true}"
    "  edge compensation on||{edge_compensation: true}"
    "  occlusion compensation on||{occlusion_compensation: true}"
)
echo "| settings ($PRESET x3, $DETECTOR) | MOTA | IDF1 | IDSW | truss ACC | mature ACC | immature ACC | fruit R² | worst run: MOTA / truss / fruit ACC |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
for v in "${variants[@]}"; do
    IFS='|' read -r name flags yaml <<< "$v"
    if [ -n "${ONLY:-}" ] && ! grep -qE "$ONLY" <<< "$name"; then continue; fi
    echo "$yaml" > "$WORK/settings.yaml"
    out=""
    for r in "${runs[@]}"; do
        set -- $r
        "$TRUSS" count "$WORK/run-$1" --out "$WORK/count-$1" --detector "$DETECTOR" $flags \
            --config "$WORK/settings.yaml" --json > /dev/null
        out+="$("$TRUSS" eval "$WORK/run-$1" "$WORK/count-$1" --json)"$'\n'
    done
    printf '%s' "$out" | python3 -c "
import json, sys
rows = [json.loads(l) for l in sys.stdin if l.strip()]
m = lambda k: sum(r[k] for r in rows) / len(rows)
lo = lambda *ks: min(r[k] for r in rows for k in ks)
print('| ' + sys.argv[1] + ' | %.3f | %.3f | %.1f | %.3f | %.3f | %.3f | %.2f | %.3f / %.3f / %.3f |' % (m('mota'), m('idf1'), m('idsw'), m('truss_acc'), m('mature_acc'), m('immature_acc'), m('fruit_r2'), lo('mota'), lo('truss_acc'), lo('mature_acc', 'immature_acc')))
" "$name"
done
