# Sourced by tools/sweep_track_score.sh (needs $TRUSS): the tuning rows it counts.
# tuning_row SEED DIR simulates the row-short run of SEED with 2% odometry noise, lighting by seed (7 noon,
# 8 evening, 9 morning, ...), into DIR, unless DIR already holds it.
tuning_row() {
    local seed=$1 out=$2 light
    light=$(echo morning noon evening | cut -d' ' -f$((seed % 3 + 1)))
    if [ ! -f "$out/.complete" ]; then
        "$TRUSS" sim --preset row-short --seed "$seed" --lighting "$light" --odometry-noise 0.02 --out "$out" > /dev/null
        touch "$out/.complete"
    fi
}
