"""The Ray Tune example: a sweep of the learner's parameters whose every trial is a study, scored
by LIFT's best window; each trial's score is the score of the same study run here."""

import importlib.util
import os
from pathlib import Path

import pytest

# Installed by python/requirements-test.txt: a missing Ray Tune is a failure, never a skip.
from ray import tune  # noqa: E402

import liftcell  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FAST = str(ROOT / "tests" / "scenes" / "lettuce_fast.ron")


def test_the_tune_sweep_scores_each_trial_by_its_study(tmp_path, tmp_path_factory, monkeypatch):
    import ray

    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    spec = importlib.util.spec_from_file_location("tune_sweep", ROOT / "python" / "examples" / "tune_sweep.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    ray.init(num_cpus=2, include_dashboard=False, configure_logging=False, _temp_dir=str(tmp_path_factory.mktemp("rt")))  # short: Ray's socket paths
    try:
        trials = example.main([FAST, "--rollouts", "1", "--episodes", "6", "--seed", "3", "--c-alpha", "0.9", "0.99", "--epsilon0", "0.9", "--n-adapt", "1", "--storage", str(tmp_path / "tune")])
    finally:
        ray.shutdown()
    assert sorted(c["c_alpha"] for c, _ in trials) == [0.9, 0.99]
    assert trials[0][1]["best_window"] >= trials[1][1]["best_window"], "best first"
    for config, metrics in trials:
        scene = tmp_path / f"c{config['c_alpha']}.ron"
        scene.write_text(example.trial_scene(FAST, config["c_alpha"], config["epsilon0"], config["n_adapt"]))
        summary = liftcell.run(scene, algorithm="lift", rollouts=1, episodes=6, seed=3, out=tmp_path / f"out{config['c_alpha']}")
        assert metrics["best_window"] == summary["success_best_window"]["mean"]
        assert metrics["last_window"] == summary["success_last_window"]["mean"]
    assert any(os.scandir(tmp_path / "tune")), "Tune kept its results where it was told"
