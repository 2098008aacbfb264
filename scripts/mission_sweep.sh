#!/usr/bin/env bash
# The seed mission's robustness: the main job over variations of the simulator step, friction
# model, control rate and stride, and over other goal lists, two runs at a time. Prints one
# line per run from its summary JSON and the count that reached every goal.
#
#     bash scripts/mission_sweep.sh [OUT_DIR]     (default target/mission-sweep)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-target/mission-sweep}
mkdir -p "$out"
cargo build --release --locked --quiet
bin=$PWD/target/release/hexapodd

variations() {
    for dt in 0.0005 0.001 0.002; do
        for friction in viscous stick-slip; do echo "--dt $dt --friction $friction"; done
    done
    echo "--rate 40"
    echo "--rate 60"
    echo "--step 0.04"
    echo "--step 0.045"
    for step in 0.055 0.06 0.065; do
        for dt in 0.0005 0.001; do echo "--step $step --dt $dt"; done
    done
    for goals in 11,16 12,4,16 13,16 14,7,16 16 2,8,16 5,9,16 6,10,16 7,12,16 10,3,16; do
        echo "--goals $goals"
    done
}

run() {
    local args=$1 name
    name=$(echo "$args" | tr -d ' -' | tr ',' '_')
    # shellcheck disable=SC2086
    "$bin" --sim $args --quiet --log "$out/$name.mcap" --summary "$out/$name.json" \
        >"$out/$name.txt" 2>&1 || true
    python3 - "$out/$name.json" "$args" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]:<34} {s['goals_reached']}/{s['goals_total']}  {s['distance_m']:5.1f} m "
      f"{s['sim_time_s']:5.0f} s  tape {s['tape_distance_mean_m']:.4f} m  "
      f"ZMP min {s['zmp_margin_min_m']:+.4f} m  {s['outcome'][:90]}")
EOF
}
export -f run
export bin out

variations | xargs -P2 -I{} bash -c 'run "{}"' | sort | tee "$out/summary.txt"
echo "all goals reached: $(grep -c -E ' ([0-9]+)/\1 ' "$out/summary.txt") of $(wc -l <"$out/summary.txt") runs"
