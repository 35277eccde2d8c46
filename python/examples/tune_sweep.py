"""A Ray Tune sweep of LIFT's learner parameters (c_alpha, epsilon0, n_adapt): each trial is a
whole study of the scene with those values (a scene file that includes the scene and
overrides `learner:`), scored by LIFT's best moving-average success window.

    pip install "ray[tune]"
    python python/examples/tune_sweep.py scenes/lettuce_sim.ron --rollouts 2 --episodes 60
    python python/examples/tune_sweep.py SCENE --c-alpha 0.97 0.99 --epsilon0 0.9 --n-adapt 1 2 --address auto
"""

import argparse
import tempfile
from pathlib import Path

import ray
import ray.train
from ray import tune

import liftcell


def trial_scene(base, c_alpha, epsilon0, n_adapt):
    """A scene file's text: `base` with the learner's three parameters overridden."""
    return f'Scene(include: ["{Path(base).resolve()}"], learner: (c_alpha: {c_alpha!r}, epsilon0: {epsilon0!r}, n_adapt: {n_adapt}))\n'


def trial(config):
    with tempfile.TemporaryDirectory() as d:
        scene = Path(d) / "trial.ron"
        scene.write_text(trial_scene(config["scene"], config["c_alpha"], config["epsilon0"], config["n_adapt"]))
        summary = liftcell.run(scene, algorithm="lift", rollouts=config["rollouts"], episodes=config["episodes"], seed=config["seed"], out=Path(d) / "out")
    best = summary["success_best_window"]
    return {"best_window": best["mean"], "best_window_std": best["std"], "last_window": summary["success_last_window"]["mean"]}


def main(argv=None):
    """Runs the sweep; returns `[(config, metrics)]` of every trial, best first."""
    p = argparse.ArgumentParser()
    p.add_argument("scene")
    p.add_argument("--rollouts", type=int, default=2)
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--seed", type=int, default=2019)
    p.add_argument("--c-alpha", type=float, nargs="+", default=[0.97, 0.99])
    p.add_argument("--epsilon0", type=float, nargs="+", default=[0.8, 0.9])
    p.add_argument("--n-adapt", type=int, nargs="+", default=[1, 2])
    p.add_argument("--address", default=None, help="a running Ray cluster (e.g. auto); default: a local one")
    p.add_argument("--storage", default=None, help="where Tune keeps its results (default ~/ray_results)")
    args = p.parse_args(argv)
    if not ray.is_initialized():
        ray.init(address=args.address, include_dashboard=False, configure_logging=False)
    space = {
        "scene": str(Path(args.scene).resolve()),  # Tune runs each trial in a folder of its own
        "rollouts": args.rollouts,
        "episodes": args.episodes,
        "seed": args.seed,
        "c_alpha": tune.grid_search(args.c_alpha),
        "epsilon0": tune.grid_search(args.epsilon0),
        "n_adapt": tune.grid_search(args.n_adapt),
    }
    run_config = ray.train.RunConfig(storage_path=str(Path(args.storage).resolve()) if args.storage else None, verbose=0)
    results = tune.Tuner(trial, param_space=space, tune_config=tune.TuneConfig(metric="best_window", mode="max"), run_config=run_config).fit()
    if results.errors:
        raise RuntimeError(f"{len(results.errors)} trials failed: {results.errors[0]}")
    best = results.get_best_result()
    print(f"best: c_alpha {best.config['c_alpha']}, epsilon0 {best.config['epsilon0']}, n_adapt {best.config['n_adapt']}: best window {best.metrics['best_window']:.3f}")
    trials = sorted(((r.config, r.metrics) for r in results), key=lambda t: -t[1]["best_window"])
    for config, metrics in trials:
        print(f"  c_alpha {config['c_alpha']}, epsilon0 {config['epsilon0']}, n_adapt {config['n_adapt']}: {metrics['best_window']:.3f}")
    return trials


if __name__ == "__main__":
    main()
