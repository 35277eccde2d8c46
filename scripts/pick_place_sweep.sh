#!/usr/bin/env bash
# The acceleration sweep of docs/arm.md: the pick-and-place cell on three trips whose palm
# peaks at about 1, 3 and 6 m/s² (scenes/pick_place_sweep/), each with
#   - the planned trip (liftcell trip),
#   - LIFT learning (liftcell run: the scene's 10 × 300),
#   - constant forces of 15, 22.5 and 30 N on 100 heads (liftcell force-sweep),
# then sweep.md (the table) and sweep.svg (success and force ratio against the peak
# acceleration). Needs `cargo build --release` first; uses target/release/liftcell or
# $LIFTCELL_BIN.
#   scripts/pick_place_sweep.sh OUT_DIR
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/pick_place_sweep.sh OUT_DIR}
bin=${LIFTCELL_BIN:-target/release/liftcell}
mkdir -p "$out"
for a in a1 a3 a6; do
  scene=scenes/pick_place_sweep/accel_$a.ron
  "$bin" trip "$scene" --out "$out/$a/trip" >/dev/null
  "$bin" run "$scene" --out "$out/$a/lift" --no-checkpoints --force >/dev/null 2>&1
  "$bin" force-sweep "$scene" --forces 15,22.5,30 --objects 100 >"$out/$a/force_sweep.json"
done
python3 scripts/pick_place_sweep_figure.py "$out"
