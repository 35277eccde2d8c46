"""A random agent on liftcell.GraspVectorEnv: env steps per second (one step = one control
tick of every cell) for N cells stepped in parallel, and the Python-side cost of one ``step``:
its wall time beyond the part where the cells run (in Rust, the GIL released), with the cost
of handing work to the other cores and back shown apart. The last column is the share of the
cells' time spent in steps where some cell resets (the next object's vision and the closing
of the hand, tens of control ticks in one step), time in which the other cells wait. Each N is measured ``--repeats``
times, the N interleaved, and the median is shown, as a shared machine's speed drifts.

    python python/examples/throughput.py scenes/lettuce_sim.ron --steps 2000 --repeats 5
"""

import argparse
import time

import numpy as np

import liftcell


def measure(scene, n, steps, seed):
    """`(ticks/s through env.step, ticks/s of the cells' parallel part alone, Python-side s per
    step (array), hand-over s per step (array), share of the parallel part's time in steps
    where some cell resets)` over `steps` steps of `n` cells with random actions."""
    env = liftcell.GraspVectorEnv(scene, num_envs=n)
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(env.single_action_space.n, size=(steps + 20, n))
    for a in actions[:20]:  # warm up
        env.step(a)
    step_s, wall_s, python_s, handover_s = (np.empty(steps) for _ in range(4))
    resets = np.zeros(steps, dtype=bool)
    ended = np.zeros(n, dtype=bool)
    for i, a in enumerate(actions[20:]):
        t = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(a)
        step_s[i] = time.perf_counter() - t
        wall, slowest = env.last_timing
        wall_s[i], python_s[i], handover_s[i] = wall, step_s[i] - wall, wall - slowest
        resets[i], ended = ended.any(), terminated | truncated
    env.close()
    return n * steps / step_s.sum(), n * steps / wall_s.sum(), python_s, handover_s, wall_s[resets].sum() / wall_s.sum()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args()
    sizes = (1, 2, 8)
    runs = {n: [] for n in sizes}
    for _ in range(args.repeats):
        for n in sizes:
            runs[n].append(measure(args.scene, n, args.steps, args.seed))
    base = np.median([r[0] for r in runs[1]])
    print(f"{args.steps} steps × {args.repeats} repeats; medians")
    cells_base = np.median([r[1] for r in runs[1]])
    print("N | ticks/s through env.step | × N = 1 | ticks/s of the cells' parallel part | × N = 1 | Python-side µs per step (median, mean) | hand-over µs (median) | share of the time in reset steps")
    for n in sizes:
        rate, cells = np.median([r[0] for r in runs[n]]), np.median([r[1] for r in runs[n]])
        py = np.concatenate([r[2] for r in runs[n]]) * 1e6
        hand = np.concatenate([r[3] for r in runs[n]]) * 1e6
        reset_share = np.median([r[4] for r in runs[n]])
        print(f"{n} | {rate:8.0f} | {rate / base:.2f} | {cells:8.0f} | {cells / cells_base:.2f} | {np.median(py):5.1f}, {py.mean():5.1f} | {np.median(hand):5.1f} | {reset_share:.2f}")


if __name__ == "__main__":
    main()
