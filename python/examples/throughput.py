"""A random agent on liftcell.GraspVectorEnv: control ticks per second (env steps × envs) for
N cells, through the lockstep ``step`` and through the asynchronous ``send``/``recv``, and the
Python-side cost of one ``step``: its wall time beyond the part where the cells run (in Rust,
the GIL released), with the cost of handing work to the other cores and back shown apart.

A shared machine's speed drifts (by up to 2× between minutes on this project's), so the
configurations run in short interleaved bursts, each burst of each one right after the others,
and the totals are compared: every configuration sees the same machine.

    python python/examples/throughput.py scenes/lettuce_sim.ron --bursts 40 --burst 100
"""

import argparse
import time

import numpy as np

import liftcell


class Lockstep:
    """`env.step` of N envs; records per step its wall time, the part in Rust where the cells
    run, the hand-over within it, and whether some env reset in it."""

    def __init__(self, scene, n, seed):
        self.env, self.n = liftcell.GraspVectorEnv(scene, num_envs=n), n
        self.env.reset(seed=seed)
        self.rng = np.random.default_rng(seed)
        self.ended = np.zeros(n, dtype=bool)
        self.clear()

    def clear(self):
        self.step_s, self.wall_s, self.handover_s, self.reset = [], [], [], []

    def burst(self, steps):
        actions = self.rng.integers(self.env.single_action_space.n, size=(steps, self.n))
        for a in actions:
            t = time.perf_counter()
            _, _, terminated, truncated, _ = self.env.step(a)
            self.step_s.append(time.perf_counter() - t)
            wall, busiest = self.env.last_timing
            self.wall_s.append(wall)
            self.handover_s.append(wall - busiest)
            self.reset.append(self.ended.any())
            self.ended = terminated | truncated

    def ticks_per_s(self):
        return self.n * len(self.step_s) / sum(self.step_s)


class Async:
    """`recv` the first env to finish (batch 1) and `send` it its next action."""

    def __init__(self, scene, n, seed):
        self.env, self.n = liftcell.GraspVectorEnv(scene, num_envs=n, batch_size=1), n
        self.env.async_reset(seed=seed)
        self.rng = np.random.default_rng(seed)
        self.clear()

    def clear(self):
        self.seconds, self.ticks = 0.0, 0

    def burst(self, steps):
        actions = self.rng.integers(self.env.single_action_space.n, size=(steps * self.n, 1))
        t = time.perf_counter()
        for a in actions:
            self.env.send(a, env_id=self.env.recv()[4]["env_id"])
        self.seconds += time.perf_counter() - t
        self.ticks += len(actions)

    def ticks_per_s(self):
        return self.ticks / self.seconds


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--bursts", type=int, default=40)
    p.add_argument("--burst", type=int, default=100, help="env steps per env and burst")
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    configs = {("step", n): Lockstep(args.scene, n, args.seed) for n in (1, 2, 8)}
    configs.update({("async", n): Async(args.scene, n, args.seed) for n in (2, 8)})
    for c in configs.values():
        c.burst(10)  # warm up, not counted
        c.clear()
    for _ in range(args.bursts):
        for c in configs.values():
            c.burst(args.burst)
    base = configs[("step", 1)].ticks_per_s()
    print(f"{args.bursts} interleaved bursts of {args.burst} steps per env")
    print("interface | N | ticks/s | × step N = 1 | ticks/s of the cells' parallel part | Python-side µs per step (median, mean) | hand-over µs (median) | time in steps where an env resets")
    for (kind, n), c in configs.items():
        rate = c.ticks_per_s()
        if kind == "step":
            step, wall = np.array(c.step_s), np.array(c.wall_s)
            py, hand = (step - wall) * 1e6, np.array(c.handover_s) * 1e6
            resets = wall[np.array(c.reset)].sum() / wall.sum()
            print(f"step | {n} | {rate:6.0f} | {rate / base:.2f} | {n * len(wall) / wall.sum():6.0f} | {np.median(py):5.1f}, {py.mean():5.1f} | {np.median(hand):4.1f} | {resets:.2f}")
        else:
            print(f"send/recv | {n} | {rate:6.0f} | {rate / base:.2f} | | | |")


if __name__ == "__main__":
    main()
