"""A tabular Q-learning agent on liftcell/InitialForce-v0, in plain numpy: the outer loop's
job (choose the initial force from the object's visual features) learned from the outer
reward alone, without LIFT's dominance assumptions. It prints the success rate per block of
episodes: it rises as the agent learns which forces hold which heads.

    python python/examples/q_learning.py scenes/lettuce_sim.ron --episodes 300
"""

import argparse

import gymnasium as gym
import numpy as np

import liftcell  # noqa: F401  (registers the environments)


def state_of(features, bins, per_feature):
    """The feature vector's discrete state: each feature's range (the food's learner ranges)
    in `per_feature` bins (coarser than LIFT's 10: a table without LIFT's assumptions
    learns from each visit alone)."""
    index = 0
    for x, f in zip(features, bins):
        d = f["bins"]
        k = int(min(max(np.floor((x - d["min"]) / (d["max"] - d["min"]) * per_feature), 0), per_feature - 1))
        index = index * per_feature + k
    return index


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--seed", type=int, default=2019)
    p.add_argument("--block", type=int, default=50)
    p.add_argument("--bins", type=int, default=3, help="bins per feature")
    args = p.parse_args()

    env = gym.make("liftcell/InitialForce-v0", scene=args.scene).unwrapped
    bins = env.learning["features"]
    n_states = args.bins ** len(bins)
    q = np.ones((n_states, env.action_space.n))
    rng = np.random.default_rng(args.seed)
    alpha, epsilon = 0.3, 0.5
    successes = []
    obs, _ = env.reset(seed=args.seed)
    for episode in range(args.episodes):
        s = state_of(obs, bins, args.bins)
        greedy = np.flatnonzero(q[s] == q[s].max())
        a = int(rng.integers(env.action_space.n)) if rng.random() < epsilon else int(greedy[len(greedy) // 2])
        _, reward, _, _, info = env.step(a)
        q[s, a] += alpha * (reward - q[s, a])
        successes.append(info["success"])
        epsilon *= 0.985
        obs, _ = env.reset()
        if (episode + 1) % args.block == 0:
            print(f"episodes {episode + 2 - args.block:4d}–{episode + 1:4d}: success {np.mean(successes[-args.block:]):.2f}")
    return successes


if __name__ == "__main__":
    main()
