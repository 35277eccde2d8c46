"""A random agent on liftcell.GraspVectorEnv: control ticks per second for N cells stepped in
parallel, and the Python-side cost of one ``step`` beyond the cells' own ticks (the same
commands sent straight to the Rust ``VecCell``).

    python python/examples/throughput.py scenes/lettuce_sim.ron --steps 300
"""

import argparse
import time

import numpy as np

import liftcell


def measure(scene, n, steps, seed):
    env = liftcell.GraspVectorEnv(scene, num_envs=n)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(env.single_action_space.n, size=n))
    through_env = (time.perf_counter() - t) / steps
    # The same ticks without the environment: one tick of every cell at a mid-range force,
    # episodes restarted where they end (as the environment's autoreset does).
    cells = liftcell._liftcell.VecCell(env._scene, n, seed=seed)
    mid = env._initial
    modes = [(1, mid)] * n
    t = time.perf_counter()
    for _ in range(steps):
        out = cells.step(modes)
        modes = [(1, mid) if record else (0, mid) for _, record in out]
    raw = (time.perf_counter() - t) / steps
    return n / through_env, n / raw, through_env - raw


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    base = None
    for n in (1, 2, 8):
        env_rate, raw_rate, overhead = measure(args.scene, n, args.steps, args.seed)
        base = base or env_rate
        print(f"N = {n}: {env_rate:7.0f} ticks/s through the env ({env_rate / base:.2f}× N = 1), {raw_rate:7.0f} ticks/s raw; Python-side cost of one step {overhead * 1e6:7.1f} µs")


if __name__ == "__main__":
    main()
