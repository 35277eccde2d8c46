#!/usr/bin/env bash
# Where the whole cell's time goes: `perf record` over one roll-out of the thesis scene on one
# thread (vision in the loop), then the self time of every symbol grouped into the rows of the
# README's profile table ("Where the whole cell's time goes").
#
#   scripts/profile.sh [EPISODES] [OUT]     (defaults 100 and /tmp/liftcell-profile)
#
# Needs `perf` (Debian's linux-perf) and `cargo build --release` first; uses
# target/release/liftcell or $LIFTCELL_BIN. Prints the table as Markdown.
set -euo pipefail
cd "$(dirname "$0")/.."
episodes=${1:-100}
out=${2:-/tmp/liftcell-profile}
bin=${LIFTCELL_BIN:-target/release/liftcell}
mkdir -p "$out"
RAYON_NUM_THREADS=1 perf record -q -F 1999 -o "$out/perf.data" "$bin" run scenes/lettuce_sim.ron \
  --rollouts 1 --episodes "$episodes" --out "$out/run" --no-checkpoints --force >/dev/null 2>&1
perf report -i "$out/perf.data" --stdio --no-children --sort symbol 2>/dev/null >"$out/report.txt"
python3 - "$out/report.txt" "$out/run/summary.json" <<'EOF'
import json, re, sys

# First match wins: the order puts the specific rows before the catch-alls.
GROUPS = [
    ("the simulated depth camera (`sim-rapier` camera.rs)", r"liftcell_sim_rapier::camera"),
    ("texel sensing (`sim-rapier` sensing.rs)", r"liftcell_sim_rapier::sensing"),
    ("the simulation backend's own systems (servo, world build, arm)", r"liftcell_sim_rapier"),
    ("the vision pipeline (`core::vision`, imageproc)", r"liftcell_core::vision|imageproc"),
    ("ECS and the core systems (controller, afferents, learner, results)", r"liftcell|bevy_"),
    ("libm (trigonometry)", r"^_*(a?sin|a?cos|a?tan|atan2|exp|log|pow|hypot|sincos|fmod)f?(_finite)?(@.*)?$"),
    ("memmove, memset, malloc, free", r"mem(move|cpy|set)|malloc|^_?_?free|realloc|calloc|_int_(malloc|free)|unlink_chunk|cfree"),
    ("rapier solver: joints (constraint build, update and solve)", r"rapier3d::dynamics::solver::joint_constraint"),
    ("rapier solver: contacts", r"rapier3d::dynamics::solver::contact_constraint"),
    ("rapier solver: island staging, grouping, worker sync", r"rapier3d::dynamics::solver"),
    ("rapier broad phase (BVH)", r"broad_phase|partitioning::bvh"),
    ("rapier narrow phase and shape queries (parry)", r"narrow_phase|parry3d"),
    ("rapier island manager", r"island_manager"),
    ("rapier step, integration, CCD, body bookkeeping", r"rapier3d|glam|simba"),
]

shares = {name: 0.0 for name, _ in GROUPS}
shares["other"] = 0.0
samples = None
for line in open(sys.argv[1], encoding="utf-8", errors="replace"):
    if samples is None:
        m = re.match(r"# Samples: (\d+)(K?)", line)
        if m:
            samples = int(m.group(1)) * (1000 if m.group(2) else 1)
    m = re.match(r"\s+([\d.]+)%\s+\[[.k]\]\s+(.*)$", line)
    if not m:
        continue
    # The symbol, without the report's trailing columns (`-  -`).
    share, symbol = float(m.group(1)), re.split(r"\s{2,}", m.group(2).strip())[0]
    for name, pattern in GROUPS:
        if re.search(pattern, symbol):
            shares[name] += share
            break
    else:
        shares["other"] += share
summary = json.load(open(sys.argv[2]))
print(f"{summary['wall_s']:.2f} s for {summary['simulated_s']:.1f} simulated seconds: "
      f"{1000 * summary['wall_s'] / summary['simulated_s']:.2f} ms per simulated second; {samples} samples")
print()
print("| where | share |")
print("|---|---|")
for name, share in shares.items():
    print(f"| {name} | {share:.1f} % |")
EOF
