"""The Python package: scenes and their errors, the cell's arrays, the Gymnasium environments
(spaces, check_env, determinism), studies from Python and their shards."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import liftcell

ROOT = Path(__file__).resolve().parents[2]
SCENE = str(ROOT / "scenes" / "lettuce_sim.ron")
FAST = str(ROOT / "tests" / "scenes" / "lettuce_fast.ron")


def test_a_broken_scene_raises_scene_error_with_every_located_line():
    broken = ROOT / "tests" / "scenes" / "broken" / "two_problems.ron"
    with pytest.raises(liftcell.SceneError) as e:
        liftcell.load_scene(broken)
    lines = str(e.value).splitlines()
    assert len(lines) == 2
    assert all(line.startswith(f"{broken}:") for line in lines)
    assert "learner.gamma" in lines[0] and "experiment.episodes" in lines[1]


def test_a_scene_loads_with_its_feed():
    s = liftcell.load_scene(SCENE)
    assert s.name == "lettuce_sim" and s.food_types == ["lettuce"] and s.rate_hz == 30.0
    assert s.experiment == (10, 300, 2019)


def test_the_cell_steps_and_its_arrays_have_the_pads_real_grids():
    cell = liftcell.Cell(SCENE, seed=3)
    obs, record = cell.reset(12.0)
    assert record is None and obs.phase == "Holding"
    assert [t.shape for t in obs.texels] == [(14, 6), (13, 6)] * 3
    assert all(t.dtype == np.uint16 for t in obs.texels)
    assert obs.position_rad.shape == (7,) and obs.features.shape == (2,)
    assert obs.contacts.dtype == bool and obs.contacts.all()
    for _ in range(400):
        obs, record = cell.tick(12.0)
        if record:
            break
    assert record is not None and record["reason"] in ("held", "dropped", "slipped")
    assert abs(obs.desired_force_n - 12.0) < 1e-9 or record is not None
    with pytest.raises(ValueError):
        cell.tick(float("nan"))
    # Without a force, the episode starts at the middle action's, as Grasp-v0's does.
    obs, record = cell.reset()
    a = cell.learning["actions"]
    assert record is None and obs.desired_force_n == pytest.approx(a["min_n"] + (a["n"] - 1) // 2 * (a["max_n"] - a["min_n"]) / (a["n"] - 1))


@pytest.mark.parametrize("continuous", [False, True])
def test_grasp_env_passes_check_env(continuous):
    env = gym.make("liftcell/Grasp-v0", scene=SCENE, continuous=continuous).unwrapped
    check_env(env, skip_render_check=True)
    assert isinstance(env.action_space, gym.spaces.Box if continuous else gym.spaces.Discrete)


def test_initial_force_env_passes_check_env():
    env = gym.make("liftcell/InitialForce-v0", scene=SCENE).unwrapped
    check_env(env, skip_render_check=True)
    assert env.action_space.n == 20 and env.observation_space.shape == (2,)


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    seen = [obs]
    rewards = []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        seen.append(obs)
        rewards.append(r)
        if terminated or truncated:
            obs, _ = env.reset()
            seen.append(obs)
    return np.array(seen), np.array(rewards)


def test_the_same_seed_and_actions_give_the_same_observations_and_rewards():
    env = gym.make("liftcell/Grasp-v0", scene=SCENE, observe_texels=True).unwrapped
    actions = [9, 10, 11, 12, 0, 0, 0, 19] * 15
    a = rollout(env, 5, actions)
    b = rollout(env, 5, actions)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    c = rollout(env, 6, actions)
    assert not np.array_equal(a[0][0], c[0][0]), "another seed, another object"


def test_the_rewards_are_the_thesis_rewards():
    env = gym.make("liftcell/InitialForce-v0", scene=SCENE).unwrapped
    env.reset(seed=1)
    _, r_top, _, _, info = env.step(19)
    # Held at the top force: 1 − 0.5·19/19.
    assert info["success"] and r_top == pytest.approx(0.5)
    env.reset()
    _, r_bottom, _, _, info = env.step(0)
    # The lowest force holds no head: r0 = −10.
    assert not info["success"] and r_bottom == -10.0
    g = gym.make("liftcell/Grasp-v0", scene=SCENE).unwrapped
    g.reset(seed=1)
    rewards, info = [], {}
    for _ in range(300):
        _, r, terminated, _, info = g.step(0)
        rewards.append(r)
        if terminated:
            break
    assert rewards[-1] == -1000.0 and not info["success"], "1.5 N drops the lettuce"
    assert all(0.0 < r <= 1.0 for r in rewards[:-1])


def test_run_from_python_writes_what_the_cli_writes_and_shards_merge(tmp_path):
    whole = liftcell.run(FAST, rollouts=2, episodes=3, seed=4, out=tmp_path / "whole")
    assert whole["rollouts"] == 2 and whole["episodes"] == 3
    assert (tmp_path / "whole" / "episodes.csv").is_file()
    liftcell.run(FAST, rollouts=2, episodes=3, seed=4, out=tmp_path / "a", rollout_range=(0, 1))
    liftcell.run(FAST, rollouts=2, episodes=3, seed=4, out=tmp_path / "b", rollout_range=(1, 2))
    merged = liftcell.merge([tmp_path / "a", tmp_path / "b"], tmp_path / "m")
    assert (tmp_path / "whole" / "episodes.csv").read_bytes() == (tmp_path / "m" / "episodes.csv").read_bytes()
    whole.pop("wall_s"), merged.pop("wall_s")
    assert json.dumps(whole, sort_keys=True) == json.dumps(merged, sort_keys=True)
    episodes = liftcell.load_episodes(tmp_path / "whole")
    assert len(episodes) == 6


def test_the_q_learning_example_learns(monkeypatch, capsys):
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location("q_learning", ROOT / "python" / "examples" / "q_learning.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    monkeypatch.setattr(sys, "argv", ["q_learning.py", SCENE, "--episodes", "200", "--block", "50"])
    successes = example.main()
    first, last = np.mean(successes[:50]), np.mean(successes[-50:])
    assert last >= first + 0.2, f"success {first:.2f} → {last:.2f}"


def test_the_vector_env_steps_cells_in_parallel_and_autoresets_next_step():
    n = 2
    v = liftcell.GraspVectorEnv(SCENE, num_envs=n)
    obs, _ = v.reset(seed=9)
    assert obs.shape == (n, 6) and v.observation_space.shape == (n, 6)
    # Env 0 draws roll-out stream 0 of the seed: the single environment's trajectory.
    single = gym.make("liftcell/Grasp-v0", scene=SCENE).unwrapped
    s_obs, _ = single.reset(seed=9)
    assert np.array_equal(obs[0], s_obs)
    assert not np.array_equal(obs[0], obs[1]), "env 1 draws another stream"
    ended = False
    for _ in range(400):
        a = np.full(n, 0)  # the lowest force drops the lettuce
        obs, rewards, terminated, truncated, _ = v.step(a)
        s_obs, s_r, s_term, _, _ = single.step(0)
        if not ended:
            assert np.array_equal(obs[0], s_obs) and rewards[0] == s_r and terminated[0] == s_term
        if terminated[0]:
            ended = True
            assert rewards[0] == -1000.0
            obs, rewards, terminated, _, _ = v.step(a)
            # The autoreset step: env 0's new episode, no reward.
            assert rewards[0] == 0.0 and not terminated[0]
            break
    assert ended


def test_the_vector_env_gives_the_same_steps_on_any_number_of_threads():
    import time

    scene = liftcell.load_scene(SCENE)
    actions = np.random.default_rng(2).integers(20, size=(400, 3)).astype(np.float64)

    def trajectory(threads):
        v = liftcell._liftcell.GraspVec(scene, 3, seed=4, threads=threads)
        seen = [v.reset()[0]]
        for i, a in enumerate(actions):
            if i % 50 == 0:
                time.sleep(0.01)  # the helpers fall asleep: the step must still come
            obs, rewards, terminated, truncated, _ = v.step(a)
            seen.append(np.concatenate([obs.ravel(), rewards, terminated, truncated]))
        return np.concatenate([s.ravel() for s in seen])

    one, three = trajectory(1), trajectory(3)
    assert np.array_equal(one, three)


def test_a_bad_action_is_refused_before_any_cell_moves():
    v = liftcell.GraspVectorEnv(SCENE, num_envs=2)
    first, _ = v.reset(seed=1)
    with pytest.raises(ValueError, match="env 1: action 20 is outside 0..19"):
        v.step(np.array([3, 20]))
    with pytest.raises(ValueError, match="env 0: the action must be finite"):
        v._cells.step(np.array([np.nan, 3.0]))
    with pytest.raises(ValueError, match="3 actions for 2 cells"):
        v._cells.step(np.array([1.0, 2.0, 3.0]))
    # Nothing moved: the next step is the first tick of the same episodes in both cells.
    single = gym.make("liftcell/Grasp-v0", scene=SCENE).unwrapped
    single.reset(seed=1)
    obs, *_ = v.step(np.array([3, 3]))
    assert np.array_equal(obs[0], single.step(3)[0])


def test_vision_measure_finds_a_box_on_the_support():
    k = (385.0, 385.0, 320.0, 240.0)
    reference = np.full((480, 640), 600, dtype=np.uint16)
    obj = reference.copy()
    obj[220:260, 270:370] = 550  # a 100 × 40 px block 50 mm above the support
    found = liftcell.vision.measure(reference, obj, k)
    assert len(found) == 1
    o = found[0]
    assert o["l_a_mm"] == pytest.approx(100 * 550 / 385, rel=0.08)
    assert o["w_a_mm"] == pytest.approx(40 * 550 / 385, rel=0.15)
    assert o["h_a_mm"] == pytest.approx(50, abs=2)
    with pytest.raises(ValueError, match="vision"):
        liftcell.vision.measure(reference, reference, k)
    with pytest.raises(ValueError, match="2-D"):
        liftcell.vision.measure(reference.ravel(), obj.ravel(), k)


def test_the_cells_arrays_match_the_clis_recording_of_the_same_seed(tmp_path):
    # The CLI's study, recorded: the first object of roll-out 0 of seed 13 …
    liftcell.run(FAST, rollouts=1, episodes=1, seed=13, out=tmp_path / "run", record=tmp_path / "rec")
    recorded = json.loads((tmp_path / "rec" / "episodes.jsonl").read_text().splitlines()[0])
    ticks = [json.loads(line) for line in (tmp_path / "rec" / "ticks.jsonl").read_text().splitlines()]
    # … is the cell's first object of the same seed and roll-out, measured by the same vision.
    obs, _ = liftcell.Cell(FAST, seed=13).begin()
    assert obs.features.tolist() == recorded["features"]
    assert [t.size for t in obs.texels] == [len(p) for p in ticks[0]["pads"]]
    assert all(t.dtype == np.uint16 for t in obs.texels) and obs.position_rad.dtype == np.float64
    assert obs.position_rad.tolist() == pytest.approx(ticks[0]["position_rad"], abs=0.5)


def test_run_time_food_plugins_load_from_python(monkeypatch):
    # `cargo build` leaves the library in target/release, `cargo test` in target/release/deps.
    dirs = [ROOT / "target" / "release", ROOT / "target" / "release" / "deps"]
    plugin_dir = next((d for d in dirs if (d / "libliftcell_food_bell_pepper.so").is_file()), None)
    if plugin_dir is None:
        pytest.fail("the bell-pepper plugin is not built: run `cargo build --release -p liftcell-food-bell-pepper` first (scripts/test.sh builds it)")
    monkeypatch.setenv("LIFTCELL_PLUGIN_PATH", str(plugin_dir))
    s = liftcell.load_scene(ROOT / "scenes" / "mixed_sim.ron")
    assert "bell-pepper" in s.food_types


def test_initial_force_env_with_lift_inner_loop_adapts_the_force():
    env = gym.make("liftcell/InitialForce-v0", scene=SCENE, inner="lift").unwrapped
    check_env(env, skip_render_check=True)
    env.reset(seed=3)
    a0 = 8
    constant = env.min_n + a0 * (env.max_n - env.min_n) / (env.n_actions - 1)
    means = []
    for _ in range(12):
        _, reward, terminated, _, info = env.step(a0)
        assert terminated and reward in (-10.0, pytest.approx(1.0 - 0.5 * a0 / (env.n_actions - 1)))
        means.append(info["mean_force_n"])
        env.reset()
    held = [m for m in means if m > 0]
    # LIFT's inner loop moves the force within a0..a0 + n_adapt: above the constant action's
    # force in some episode, never below it by more than the grip's own error.
    assert any(m > constant + 0.5 for m in held), (constant, means)


def test_the_async_interface_gives_each_env_the_trajectory_of_its_own_actions():
    n, steps = 3, 150
    actions = np.random.default_rng(5).integers(20, size=(n, steps)).astype(np.float64)

    def by_env_sync():
        v = liftcell.GraspVectorEnv(SCENE, num_envs=n)
        obs, _ = v.reset(seed=8)
        seen = [[obs[i]] for i in range(n)]
        for k in range(steps):
            obs, rewards, terminated, _, _ = v.step(actions[:, k])
            for i in range(n):
                seen[i].append(np.concatenate([obs[i], [rewards[i], terminated[i]]]))
        return seen

    def by_env_async():
        v = liftcell.GraspVectorEnv(SCENE, num_envs=n, batch_size=1)
        v.async_reset(seed=8)
        seen, taken = [[] for _ in range(n)], [0] * n
        while min(taken) < steps or any(len(s) <= steps for s in seen):
            obs, rewards, terminated, _, info = v.recv()
            i = int(info["env_id"][0])
            seen[i].append(obs[0] if not seen[i] else np.concatenate([obs[0], [rewards[0], terminated[0]]]))
            if taken[i] < steps:
                v.send(actions[i, taken[i]], env_id=i)
                taken[i] += 1
        return seen

    sync, asynchronous = by_env_sync(), by_env_async()
    for i in range(n):
        assert len(asynchronous[i]) == steps + 1
        assert all(np.array_equal(a, b) for a, b in zip(sync[i], asynchronous[i])), f"env {i}"


def test_the_async_interface_refuses_what_it_cannot_do():
    v = liftcell.GraspVectorEnv(SCENE, num_envs=2, batch_size=1)
    v.async_reset(seed=1)
    with pytest.raises(ValueError, match="env 0 is still running"):
        v.send([3], env_id=[0])
    with pytest.raises(ValueError, match="still running"):
        v.step(np.array([3, 3]))
    v.recv(), v.recv()
    with pytest.raises(ValueError, match="1 results asked for, 0 envs running"):
        v.recv()
    with pytest.raises(ValueError, match="env 2 does not exist"):
        v.send([3], env_id=[2])
    with pytest.raises(ValueError, match="env 1: action 25 is outside"):
        v.send([3, 25])
    # Nothing was sent by the refused calls: both envs take a step now.
    v.send([3, 3])
    ids = sorted(int(v.recv()[4]["env_id"][0]) for _ in range(2))
    assert ids == [0, 1]
    with pytest.raises(ValueError, match="batch_size 3 is outside 1..2"):
        liftcell.GraspVectorEnv(SCENE, num_envs=2, batch_size=3)


def test_the_vector_env_takes_actions_in_any_layout():
    scene = liftcell.load_scene(SCENE)
    layouts = [np.array([3, 5]), np.array([3.0, 5.0]), [3, 5], np.array([3, 5], dtype=np.int32), np.array([[3, 9], [5, 9]])[:, 0]]
    first = None
    for actions in layouts:
        v = liftcell._liftcell.GraspVec(scene, 2, seed=2)
        v.reset()
        obs = v.step(actions)[0]
        first = obs if first is None else first
        assert np.array_equal(obs, first), type(actions)
    c = liftcell._liftcell.GraspVec(scene, 2, seed=2, continuous=True)
    c.reset()
    assert c.step(np.array([[12.0], [14.0]], dtype=np.float32))[0].shape == (2, 6)
    with pytest.raises(ValueError, match="env id 0.5 is not an integer"):
        c.async_reset(), c.send([12.0], np.array([0.5]))


def test_a_vector_env_dropped_with_steps_in_flight_goes_quietly():
    import gc

    v = liftcell.GraspVectorEnv(SCENE, num_envs=4, batch_size=1)
    v.async_reset(seed=1)
    del v
    gc.collect()
    w = liftcell.GraspVectorEnv(SCENE, num_envs=2)
    obs, _ = w.reset(seed=1)
    assert obs.shape == (2, 6)


# The CLI's bounds and rules, from Python: the same checks, the same messages, ValueError.


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"rollouts": 10**9}, r"rollouts: must be within \[1, 1000\], got 1000000000"),
        ({"rollouts": 0}, r"rollouts: must be within \[1, 1000\], got 0"),
        ({"episodes": 10**12}, r"episodes: must be within \[1, 1000000\], got 1000000000000"),
        ({"rollouts": 1000, "episodes": 0}, r"episodes: must be within \[1, 1000000\], got 0"),
        ({"rollouts": 1000, "episodes": 1000000}, r"episodes: 1000 roll-outs × 1000000 episodes"),
        ({"rollouts": 2, "rollout_range": (1, 3)}, r"rollout_range: 1..3 is not a non-empty part of the study's 0..2"),
        ({"rollouts": 2, "record": "R"}, r"record: a whole recording holds one roll-out"),
        ({"rollouts": 2, "rollout_range": (1, 2), "record": "R", "record_episodes": [0]}, r"record_episodes: the episodes recorded are roll-out 0's"),
        ({"rollouts": 1, "episodes": 3, "record": "R", "record_episodes": [0, 0]}, r"record_episodes: episode 0 is named twice"),
        ({"rollouts": 1, "episodes": 3, "record": "R", "record_episodes": [3]}, r"record_episodes: episode 3 is not in the run"),
        ({"out": ""}, r"out: an empty path"),
    ],
)
def test_run_refuses_what_the_cli_refuses_before_anything_runs(tmp_path, monkeypatch, kwargs, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message):
        liftcell.run(FAST, **{"out": tmp_path / "out", **kwargs})
    # Nothing was written: no results, no recording.
    assert not (tmp_path / "out").exists() and not (tmp_path / "R").exists()
    assert list(tmp_path.iterdir()) == []


def test_the_cli_gives_the_same_message_for_the_same_value(tmp_path):
    import subprocess

    cli = ROOT / "target" / "release" / "liftcell"
    if not cli.exists():
        pytest.fail(f"{cli} is not built (cargo build --release -p liftcell)")
    done = subprocess.run([str(cli), "run", FAST, "--rollouts", "0", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert done.returncode == 2
    assert "--rollouts: must be within [1, 1000], got 0" in done.stderr
    with pytest.raises(ValueError) as e:
        liftcell.run(FAST, rollouts=0, out=tmp_path / "o")
    assert str(e.value) == "rollouts: must be within [1, 1000], got 0"


def test_run_and_merge_never_replace_a_run_without_force(tmp_path):
    liftcell.run(FAST, rollouts=1, episodes=2, seed=4, out=tmp_path / "a")
    before = (tmp_path / "a" / "episodes.csv").read_bytes()
    with pytest.raises(ValueError, match=r"holds another run .*force=True"):
        liftcell.run(FAST, rollouts=1, episodes=3, seed=5, out=tmp_path / "a")
    assert (tmp_path / "a" / "episodes.csv").read_bytes() == before
    liftcell.run(FAST, rollouts=1, episodes=3, seed=5, out=tmp_path / "a", force=True)
    assert (tmp_path / "a" / "episodes.csv").read_bytes() != before
    liftcell.run(FAST, rollouts=2, episodes=2, seed=4, out=tmp_path / "s0", rollout_range=(0, 1))
    liftcell.run(FAST, rollouts=2, episodes=2, seed=4, out=tmp_path / "s1", rollout_range=(1, 2))
    with pytest.raises(ValueError, match="holds another run"):
        liftcell.merge([tmp_path / "s0", tmp_path / "s1"], tmp_path / "a")
    liftcell.merge([tmp_path / "s0", tmp_path / "s1"], tmp_path / "a", force=True)
    (tmp_path / "f").write_text("a file")
    with pytest.raises(ValueError, match="out: .* is not a folder"):
        liftcell.merge([tmp_path / "s0", tmp_path / "s1"], tmp_path / "f")
    assert (tmp_path / "f").read_text() == "a file"


@pytest.mark.parametrize(
    "params, message",
    [
        ({"median_window_px": 10**12}, r"median_window_px must be within \[1, 101\] px"),
        ({"median_window_px": 10**5}, r"median_window_px must be within \[1, 101\] px"),
        ({"open_iterations": 10**6}, r"open_iterations must be within \[0, 100\]"),
        ({"min_area_px": 10.0, "max_area_px": 5.0}, r"min_area_px"),
    ],
)
def test_vision_measure_checks_its_parameters_before_it_runs(params, message):
    reference = np.full((480, 640), 600, dtype=np.uint16)
    with pytest.raises(ValueError, match=message):
        liftcell.vision.measure(reference, reference, (385.0, 385.0, 320.0, 240.0), params=params)


@pytest.mark.parametrize(
    "k, message",
    [
        ((1e-9, 385.0, 320.0, 240.0), r"intrinsics: fx must be within \[1, 100000\] px"),
        ((385.0, 1e12, 320.0, 240.0), r"intrinsics: fy must be within"),
        ((385.0, 385.0, 1e12, 240.0), r"intrinsics: cx must be within \[0, 640\] px"),
        ((385.0, 385.0, 320.0, -5.0), r"intrinsics: cy must be within \[0, 480\] px"),
    ],
)
def test_vision_measure_refuses_absurd_intrinsics(k, message):
    reference = np.full((480, 640), 600, dtype=np.uint16)
    with pytest.raises(ValueError, match=message):
        liftcell.vision.measure(reference, reference, k)


@pytest.mark.parametrize("force", [float("nan"), float("inf"), -1e9, -50.0, 1e9])
def test_the_cell_refuses_a_force_outside_the_food_types_range(force):
    cell = liftcell.Cell(SCENE, seed=1)
    with pytest.raises(ValueError, match=r"initial force: must be within \[0, "):
        cell.reset(force)
    cell.reset()
    with pytest.raises(ValueError, match=r"desired force: must be within \[0, "):
        cell.tick(force)


def test_a_vector_env_refuses_a_fractional_count_and_a_step_before_reset():
    with pytest.raises(ValueError, match="num_envs must be an integer, got 1.5"):
        liftcell.GraspVectorEnv(SCENE, num_envs=1.5)
    with pytest.raises(ValueError, match="batch_size must be an integer"):
        liftcell.GraspVectorEnv(SCENE, num_envs=2, batch_size=1.0)
    v = liftcell.GraspVectorEnv(SCENE, num_envs=2)
    for call in (lambda: v.step(np.array([3, 3])), lambda: v.send([3, 3]), lambda: v.recv()):
        with pytest.raises(gym.error.ResetNeeded):
            call()


def test_recv_on_another_thread_never_leaves_a_step_waiting_for_ever():
    """Thread A loops step() while thread B calls recv(): B must not take A's results (A's
    step would wait for ever); B waits for A's step and then raises, or gets nothing."""
    import threading

    v = liftcell.GraspVectorEnv(SCENE, num_envs=2, batch_size=1)
    v.reset(seed=3)
    steps, errors = [], []

    def a():
        for _ in range(60):
            steps.append(v.step(np.array([3, 3])))

    def b():
        for _ in range(200):
            try:
                v.recv()
            except ValueError as e:
                errors.append(str(e))

    ta, tb = threading.Thread(target=a, daemon=True), threading.Thread(target=b, daemon=True)
    ta.start(), tb.start()
    ta.join(timeout=300), tb.join(timeout=300)
    assert not ta.is_alive() and not tb.is_alive(), "a call blocked for ever"
    assert len(steps) == 60
    assert errors and all("envs running" in e for e in errors)


def test_merge_from_python_refuses_a_part_of_a_study_and_an_edited_shard(tmp_path):
    liftcell.run(FAST, rollouts=2, episodes=2, seed=4, out=tmp_path / "a", rollout_range=(0, 1))
    liftcell.run(FAST, rollouts=2, episodes=2, seed=4, out=tmp_path / "b", rollout_range=(1, 2))
    with pytest.raises(ValueError, match="roll-outs 1..2 are missing: the study has 2 roll-outs"):
        liftcell.merge([tmp_path / "a"], tmp_path / "part")
    shard = tmp_path / "b" / "shard.json"
    edited = json.loads(shard.read_text())
    edited["run"]["records"][0]["food_index"] = 7
    shard.write_text(json.dumps(edited))
    with pytest.raises(ValueError, match="food index 7 is not"):
        liftcell.merge([tmp_path / "a", tmp_path / "b"], tmp_path / "m")
    assert not (tmp_path / "part").exists() and not (tmp_path / "m").exists()
