# Sourced by the scripts that run a study against the emulated hand:
#   start_emulator BIN LOG [ARG…]   starts `BIN sdh-emulator --scene scenes/courgette_sim.ron
#                                   --lockstep ARG…` in the background on 127.0.0.1 (its output
#                                   in LOG), waits for it to report its hand (up to 20 s) and
#                                   sets EMULATOR_PID; fails, with what to read, if it never does
#   stop_emulator                   ends it
start_emulator() {
  local bin=$1 log=$2
  shift 2
  "$bin" sdh-emulator --scene scenes/courgette_sim.ron --lockstep "$@" >"$log" 2>&1 &
  EMULATOR_PID=$!
  for _ in $(seq 200); do
    grep -q "sdh-emulator: hand" "$log" 2>/dev/null && return 0
    kill -0 "$EMULATOR_PID" 2>/dev/null || break
    sleep 0.1
  done
  echo "the emulator did not come up; its output is in $log" >&2
  stop_emulator
  return 1
}

stop_emulator() {
  kill "$EMULATOR_PID" 2>/dev/null || true
  wait "$EMULATOR_PID" 2>/dev/null || true
}
