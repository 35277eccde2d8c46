"""A Ray Tune sweep of LIFT's learner parameters (c_alpha, epsilon0, n_adapt): each trial is a
whole study of the scene with those values (a scene file that includes the scene and
overrides `learner:`), scored by LIFT's best moving-average success window.

    pip install "ray[tune]"
    python python/examples/tune_sweep.py scenes/lettuce_sim.ron --rollouts 2 --episodes 60
"""

import argparse
import tempfile
from pathlib import Path

from ray import tune

import liftcell


def trial(config):
    base = Path(config["scene"]).resolve()
    with tempfile.TemporaryDirectory() as d:
        scene = Path(d) / "trial.ron"
        scene.write_text(
            f'Scene(include: ["{base}"], learner: (c_alpha: {config["c_alpha"]!r}, epsilon0: {config["epsilon0"]!r}, n_adapt: {config["n_adapt"]}))\n'
        )
        summary = liftcell.run(scene, algorithm="lift", rollouts=config["rollouts"], episodes=config["episodes"], seed=config["seed"], out=Path(d) / "out")
    best = summary["success_best_window"]
    return {"best_window": best["mean"], "best_window_std": best["std"], "last_window": summary["success_last_window"]["mean"]}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--rollouts", type=int, default=2)
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--seed", type=int, default=2019)
    args = p.parse_args()
    space = {
        "scene": str(Path(args.scene).resolve()),  # Tune runs each trial in a folder of its own
        "rollouts": args.rollouts,
        "episodes": args.episodes,
        "seed": args.seed,
        "c_alpha": tune.grid_search([0.97, 0.99]),
        "epsilon0": tune.grid_search([0.8, 0.9]),
        "n_adapt": tune.grid_search([1, 2]),
    }
    results = tune.Tuner(trial, param_space=space, tune_config=tune.TuneConfig(metric="best_window", mode="max")).fit()
    best = results.get_best_result()
    print(f"best: c_alpha {best.config['c_alpha']}, epsilon0 {best.config['epsilon0']}, n_adapt {best.config['n_adapt']}: best window {best.metrics['best_window']:.3f}")
    for r in results:
        print(f"  c_alpha {r.config['c_alpha']}, epsilon0 {r.config['epsilon0']}, n_adapt {r.config['n_adapt']}: {r.metrics['best_window']:.3f}")


if __name__ == "__main__":
    main()
