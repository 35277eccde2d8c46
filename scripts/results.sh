#!/usr/bin/env bash
# Every study and measurement in docs/results/, re-run from scratch: what a change that moves
# results (physics settings, the camera's noise) has to re-run before its figures go into the
# README. Each step's full output lands in WORK/<step>/; the files docs/results/ keeps
# (summaries, reports, claims, figures) are copied to OUT/<step>/.
#
#   scripts/results.sh OUT [WORK]      (e.g. scripts/results.sh docs/results /tmp/regen)
#   scripts/results.sh OUT WORK STEP…  (only those steps)
#
# Steps: lettuce_sim experiment claims courgette_claims courgette_sim courgette_real
#        lettuce_soft mixed_sim pick_place pick_place_sweep vision_eval
#        courgette_real_vision (not in the default list: it needs a `--features ros2` build
#        and root, for the network namespace its DDS traffic runs in: tests/ros2/run.sh)
# Needs `cargo build --release --workspace` first (the bell pepper of the mixed feed is a
# run-time plugin); uses target/release/liftcell or $LIFTCELL_BIN.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/results.sh OUT [WORK] [STEP…]}
work=${2:-results/regen}
shift $(($# < 2 ? $# : 2))
steps=("$@")
[ ${#steps[@]} -gt 0 ] || steps=(lettuce_sim experiment claims courgette_claims courgette_sim courgette_real lettuce_soft mixed_sim pick_place pick_place_sweep vision_eval)
bin=${LIFTCELL_BIN:-target/release/liftcell}
mkdir -p "$out" "$work"

# Keep what OUT keeps of a study folder: where OUT/<step>/ already holds files, exactly those
# are refreshed (docs/results keeps the figures of some studies and not of others); into an
# empty one go the summaries, reports, claims and figures.
keep() { # from to
  local from=$1 to=$2 f
  if [ -n "$(find "$to" -type f -print -quit 2>/dev/null)" ]; then
    (cd "$to" && find . -type f -print0) | while IFS= read -r -d '' f; do
      if [ -f "$from/$f" ]; then cp "$from/$f" "$to/$f"; fi
    done
    return 0
  fi
  mkdir -p "$to"
  (cd "$from" && find . \( -name summary.json -o -name report.md -o -name claims.json -o -name 'fig_*.png' \
    -o -name 'success_by_type.*' \) -print0) | while IFS= read -r -d '' f; do
    mkdir -p "$to/$(dirname "$f")"
    cp "$from/$f" "$to/$f"
  done
}

min_force_table() { # scene food → a JSON list of `min-force` at s = 0.7 … 1.2
  local scene=$1 food=$2 first=1 err
  err=$(mktemp)
  echo "["
  for s in 0.7 0.8 0.9 1.0 1.1 1.2; do
    [ $first = 1 ] || echo ","
    first=0
    # A head that no force in the range holds is an error of min-force: kept as its reason.
    RUST_BACKTRACE=0 "$bin" min-force "$scene" --scale $s 2>"$err" || {
      printf '{"food": "%s", "scale": %s, "error": "%s"}\n' "$food" "$s" \
        "$(head -1 "$err" | sed -E 's/^Error: min-force: the object \([^)]*\) is //')"
    }
  done
  echo "]"
  rm -f "$err"
}

. scripts/emulator.sh
with_emulator() { # run a command against `sdh-emulator --lockstep` on 127.0.0.1
  start_emulator "$bin" "$work/emulator.log"
  "$@" || { stop_emulator; return 1; }
  stop_emulator
}

for step in "${steps[@]}"; do
  echo "== $step ($(date +%T))"
  w=$work/$step
  rm -rf "$w"
  case $step in
    lettuce_sim)
      "$bin" run scenes/lettuce_sim.ron --out "$w" --no-checkpoints
      keep "$w" "$out/$step"
      "$bin" force-sweep scenes/lettuce_sim.ron --objects 200 >"$out/$step/force_sweep.json"
      min_force_table scenes/lettuce_sim.ron lettuce | python3 -m json.tool >"$out/$step/min_force.json" ;;
    experiment)
      "$bin" experiment scenes/lettuce_sim.ron --out "$w"
      keep "$w" "$out/$step" ;;
    claims)
      "$bin" experiment scenes/lettuce_sim.ron --algorithms lift,flat-qlambda,lift-no-assumptions --seeds 3 --out "$w"
      keep "$w" "$out/$step" ;;
    courgette_claims)
      "$bin" experiment scenes/courgette_sim.ron --algorithms lift --seeds 3 --out "$w"
      keep "$w" "$out/$step" ;;
    courgette_sim)
      "$bin" run scenes/courgette_sim.ron --out "$w" --no-checkpoints
      keep "$w" "$out/$step" ;;
    courgette_real)
      with_emulator "$bin" run scenes/courgette_real.ron --out "$w" --no-checkpoints
      keep "$w" "$out/$step" ;;
    lettuce_soft)
      "$bin" run scenes/lettuce_soft.ron --out "$w" --no-checkpoints
      keep "$w" "$out/$step"
      "$bin" force-sweep scenes/lettuce_soft.ron --forces 1.5,6,12,20,30 --objects 40 >"$out/$step/force_sweep.json" ;;
    mixed_sim)
      "$bin" run scenes/mixed_sim.ron --out "$w" --no-checkpoints
      keep "$w" "$out/$step" ;;
    pick_place)
      "$bin" experiment scenes/lettuce_pick_place.ron --out "$w"
      keep "$w" "$out/$step" ;;
    pick_place_sweep)
      scripts/pick_place_sweep.sh "$w"
      mkdir -p "$out/$step"
      cp "$w"/sweep.* "$out/$step/"
      for a in a1 a3 a6; do
        mkdir -p "$out/$step/$a"
        cp "$w/$a/force_sweep.json" "$out/$step/$a/"
        cp "$w/$a/lift/summary.json" "$out/$step/$a/lift_summary.json"
        cp "$w/$a/trip/trip.json" "$out/$step/$a/trip.json"
      done ;;
    courgette_real_vision)
      # The emulator publishes its world as a camera driver would; both inside one namespace.
      tests/ros2/run.sh bash -c '
        . scripts/emulator.sh
        start_emulator "$1" "$2/emulator.log" --ros2-camera || exit 1
        "$1" run scenes/courgette_real_vision.ron --out "$2/courgette_real_vision" --no-checkpoints; status=$?
        stop_emulator; exit $status' bash "$bin" "$work"
      keep "$w" "$out/$step" ;;
    vision_eval)
      mkdir -p "$w"
      "$bin" vision-eval scenes/lettuce_sim.ron --objects 200 >"$w/d435.txt"
      "$bin" vision-eval scenes/lettuce_sim.ron --objects 200 --model xtion --height 0.9 >"$w/xtion.txt"
      cat "$w/d435.txt" "$w/xtion.txt" ;;
    *) echo "unknown step $step" >&2; exit 2 ;;
  esac
done
echo "== done ($(date +%T))"
