#!/usr/bin/env bash
# The pick-and-place cell's cost against the fixed-frame cell's, on one core: one roll-out of
# 100 LIFT episodes of each scene, three interleaved rounds, wall time per simulated second
# and per episode (summary.json). Needs `cargo build --release` first.
#   scripts/bench_pick_place.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for _ in $(seq "$rounds"); do
  for scene in lettuce_sim lettuce_pick_place; do
    RAYON_NUM_THREADS=1 taskset -c 0 target/release/liftcell run "scenes/$scene.ron" --rollouts 1 --episodes 100 \
      --out "$out/$scene" --no-checkpoints --force >/dev/null 2>&1
    python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(f'{sys.argv[2]:20s} {1000*s[\"wall_s\"]/s[\"simulated_s\"]:.2f} ms per simulated s, {10*s[\"wall_s\"]:.1f} ms per episode')" \
      "$out/$scene/summary.json" "$scene"
  done
done
