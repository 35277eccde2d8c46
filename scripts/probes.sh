#!/usr/bin/env bash
# The probe runs whose episodes.csv a refactor must leave byte-identical:
#   the thesis scene 2 × 40, the mixed feed, the soft head, the courgette against the emulator.
# Usage: scripts/probes.sh OUT_DIR          (writes OUT_DIR/<probe>/episodes.csv)
#        scripts/probes.sh OUT_DIR BEFORE   (and compares each with BEFORE/<probe>/episodes.csv)
# Needs `cargo build --release` first; uses target/release/liftcell (or $LIFTCELL_BIN).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/probes.sh OUT_DIR [BEFORE_DIR]}
before=${2:-}
bin=${LIFTCELL_BIN:-target/release/liftcell}
mkdir -p "$out"
run() { # name, scene, extra args…
  local name=$1 scene=$2; shift 2
  "$bin" run "$scene" --out "$out/$name" --no-checkpoints --force "$@" >"$out/$name.log" 2>&1
}
run thesis scenes/lettuce_sim.ron --rollouts 2 --episodes 40
run mixed scenes/mixed_sim.ron --rollouts 2 --episodes 40
run soft scenes/lettuce_soft.ron --rollouts 1 --episodes 10
# The courgette against the emulator: the emulator in lockstep on free ports of 127.0.0.1.
. scripts/emulator.sh
start_emulator "$bin" "$out/emulator.log"
trap stop_emulator EXIT
run courgette scenes/courgette_real.ron --rollouts 1 --episodes 20
stop_emulator
status=0
if [ -n "$before" ]; then
  for p in thesis mixed soft courgette; do
    if cmp -s "$before/$p/episodes.csv" "$out/$p/episodes.csv"; then
      echo "$p: identical"
    else
      echo "$p: DIFFERS"; status=1
    fi
  done
fi
exit $status
