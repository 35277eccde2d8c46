#!/usr/bin/env python3
"""The whole cell against MuJoCo's toy pinch, side by side in one run on one core.

    python3 benches/mujoco_pinch.py [--episodes 100] [--mujoco-seconds 600]

Needs `pip install mujoco` (any 3.x or 4.x) and `cargo build --release` first; uses
target/release/liftcell, or $LIFTCELL_BIN (to compare two builds in the same minutes).

liftcell's figure is the thesis scene's whole cell: vision, 60 Hz physics, texel sensing and
the learner. It is measured as `wall_s / simulated_s` of one roll-out
(`liftcell run scenes/lettuce_sim.ron --rollouts 1 --episodes N`, one rayon thread).

MuJoCo's figure is a far simpler cell at 240 Hz. Two pads on slide joints, each driven by a
position actuator, close on a 0.6 kg box of μ = 0.5 resting on a support. The support is
then taken away and the pads hold the box for 0.5 s, then open: one grasp per simulated
second. There is no camera, no tactile model and no learner. It is measured as wall time per
simulated second, with the share of grasps that held the box (a pinch that drops everything
would be a cheaper and meaningless comparison).

Prints both figures, in ms per simulated second, and their ratio, as JSON.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PINCH = """
<mujoco model="pinch">
  <option timestep="{dt}" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="left" pos="-0.06 0 0.1">
      <joint name="l" type="slide" axis="1 0 0" range="-0.05 0.05"/>
      <geom type="box" size="0.005 0.01 0.01" friction="0.5" mass="0.05"/>
    </body>
    <body name="right" pos="0.06 0 0.1">
      <joint name="r" type="slide" axis="1 0 0" range="-0.05 0.05"/>
      <geom type="box" size="0.005 0.01 0.01" friction="0.5" mass="0.05"/>
    </body>
    <body name="object" pos="0 0 0.1">
      <freejoint/>
      <geom type="box" size="0.03 0.02 0.02" friction="0.5" mass="0.6"/>
    </body>
    <geom name="support" type="box" pos="0 0 0.07" size="0.05 0.05 0.01"/>
  </worldbody>
  <actuator>
    <position joint="l" kp="400"/>
    <position joint="r" kp="400"/>
  </actuator>
</mujoco>
"""


def mujoco_ms_per_simulated_s(seconds: float, hz: float) -> tuple[float, float]:
    """Wall ms per simulated second, and the share of grasps that held the box."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(PINCH.format(dt=1.0 / hz))
    data = mujoco.MjData(model)
    support = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "support")
    start_qpos = data.qpos.copy()
    phase = lambda s: max(1, int(s * hz))
    held = 0
    start = time.perf_counter()
    for _ in range(int(seconds)):
        # One grasp per simulated second, as the cell's episode goes: close on the supported
        # box (0.3 s), take the support away and hold (0.5 s), open (0.2 s). The steps of a
        # phase run in one call (`nstep`), so Python's call costs stay out of the figure.
        data.qpos[:] = start_qpos
        data.qvel[:] = 0.0
        model.geom_contype[support] = model.geom_conaffinity[support] = 1
        data.ctrl[:] = [0.045, -0.045]
        mujoco.mj_step(model, data, nstep=phase(0.3))
        model.geom_contype[support] = model.geom_conaffinity[support] = 0
        mujoco.mj_step(model, data, nstep=phase(0.5))
        held += data.qpos[4] > 0.05  # the box's height: still between the pads
        data.ctrl[:] = [-0.02, 0.02]
        mujoco.mj_step(model, data, nstep=phase(0.2))
    return (time.perf_counter() - start) / seconds * 1e3, held / int(seconds)


def liftcell_ms_per_simulated_s(episodes: int) -> float:
    binary = Path(os.environ.get("LIFTCELL_BIN", ROOT / "target" / "release" / "liftcell"))
    if not binary.exists():
        sys.exit(f"{binary}: build it first (cargo build --release)")
    with tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        cmd = [str(binary), "run", "scenes/lettuce_sim.ron", "--rollouts", "1", "--episodes", str(episodes), "--out", out, "--no-checkpoints", "--force"]
        subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        summary = json.loads((Path(out) / "summary.json").read_text())
    return summary["wall_s"] / summary["simulated_s"] * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100, help="liftcell episodes (one roll-out)")
    ap.add_argument("--mujoco-seconds", type=float, default=600.0, help="simulated seconds of the MuJoCo pinch")
    ap.add_argument("--mujoco-hz", type=float, default=240.0)
    args = ap.parse_args()
    ours = liftcell_ms_per_simulated_s(args.episodes)
    theirs, held = mujoco_ms_per_simulated_s(args.mujoco_seconds, args.mujoco_hz)
    import mujoco

    print(
        json.dumps(
            {
                "liftcell_ms_per_simulated_s": round(ours, 3),
                "mujoco_pinch_ms_per_simulated_s": round(theirs, 3),
                "ratio": round(ours / theirs, 2),
                "mujoco_pinch_held": held,
                "mujoco": mujoco.__version__,
                "episodes": args.episodes,
                "mujoco_hz": args.mujoco_hz,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
