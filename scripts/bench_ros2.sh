#!/usr/bin/env bash
# What publishing the live topics costs the simulated study: the thesis cell with and without
# `live:` (one roll-out of EPISODES episodes, interleaved ROUNDS times, inside a network
# namespace of its own like every DDS process here), wall time and the added cost per
# control tick. Needs a `--features ros2` build and root.
#   scripts/bench_ros2.sh [EPISODES] [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-100}
rounds=${2:-3}
bin=${LIFTCELL_BIN:-$PWD/target/release/liftcell}
tests/ros2/run.sh bash -c '
  bin=$1; episodes=$2; rounds=$3; out=$(mktemp -d)
  for r in $(seq "$rounds"); do
    for scene in scenes/lettuce_sim.ron tests/scenes/live_sim.ron; do
      rm -rf "$out/run"
      "$bin" run "$scene" --rollouts 1 --episodes "$episodes" --out "$out/run" --no-checkpoints > /dev/null 2>&1
      python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[2], round(d[\"wall_s\"], 3), round(d[\"simulated_s\"], 1))" "$out/run/summary.json" "$scene"
    done
  done | python3 -c "
import sys, collections
w = collections.defaultdict(list); sim = {}
for line in sys.stdin:
    s, wall, simulated = line.split(); w[s].append(float(wall)); sim[s] = float(simulated)
    print(line.strip())
base, live = (min(w[k]) for k in (\"scenes/lettuce_sim.ron\", \"tests/scenes/live_sim.ron\"))
ticks = sim[\"scenes/lettuce_sim.ron\"] * 30
print(f\"best of each: without {base:.2f} s, with live topics {live:.2f} s: {100 * (live - base) / base:+.1f} %, {1e6 * (live - base) / ticks:+.1f} µs per control tick ({ticks:.0f} ticks)\")
"
  rm -rf "$out"
' bash "$bin" "$episodes" "$rounds"
