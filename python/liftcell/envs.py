"""Gymnasium (1.x) environments of the cell, registered on ``import liftcell``.

``liftcell/Grasp-v0`` is the inner loop's job: one step is one 30 Hz control tick of the hold,
the action the desired force, the reward the thesis's inner reward (docs/design.md §6):
``−1000`` when the object is lost, else ``1 − 0.5·(a/(a_n − 1) + f̃/(f̃_n − 1))`` with ``a`` the
force action and ``f̃`` the disturbance's bin. ``liftcell/InitialForce-v0`` is the outer loop's:
one step is one whole episode, the action the initial force, the reward the outer reward
``r0`` (``−10`` on failure, else ``1 − 0.5·a0/(a_n − 1)``), the hold at that force.

``reset(seed=s)`` starts a fresh cell on roll-out stream 0 of seed ``s`` (the objects
``liftcell run --seed s`` draws); ``reset()`` without a seed goes on to the cell's next object.
"""

from __future__ import annotations

import json
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import liftcell


#: Bounds of the observations: a visual feature (mm) and a force (N) never exceed these.
FEATURE_MAX_MM = 1000.0
FORCE_MAX_N = 500.0


def _bin(x: float, d: dict) -> int:
    """The discretisation of docs/design.md §6: clamp(floor((x − min)/(max − min)·n), 0, n − 1)."""
    return int(min(max(np.floor((x - d["min"]) / (d["max"] - d["min"]) * d["bins"]), 0), d["bins"] - 1))


class _CellEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, scene: str, food: Optional[str] = None, continuous: bool = False):
        self._scene = liftcell.load_scene(scene)
        self._food = food or self._scene.food_types[0]
        probe = liftcell.Cell(self._scene, food=self._food, episodes=1)
        self.learning, self.max_force_n = probe.learning, probe.max_force_n
        a = self.learning["actions"]
        self.n_actions, self.min_n, self.max_n = a["n"], a["min_n"], a["max_n"]
        self.continuous = continuous
        self.action_space = spaces.Box(self.min_n, self.max_n, shape=(1,), dtype=np.float32) if continuous else spaces.Discrete(self.n_actions)
        self.n_features = len(self.learning["features"])
        self._cell: Optional[liftcell.Cell] = None
        self._seed = 0

    def force_of(self, action: Any) -> tuple:
        """`(force N, action index a)` of an action (a fractional index for a Box action)."""
        if self.continuous:
            f = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], self.min_n, self.max_n))
            return f, (f - self.min_n) / (self.max_n - self.min_n) * (self.n_actions - 1)
        a = int(action)
        if not 0 <= a < self.n_actions:
            raise ValueError(f"action {a} is outside 0..{self.n_actions - 1}")
        return self.min_n + a * (self.max_n - self.min_n) / (self.n_actions - 1), float(a)

    def _fresh(self, seed: Optional[int]) -> None:
        if seed is not None or self._cell is None:
            self._seed = 0 if seed is None else int(seed)
            self._cell = liftcell.Cell(self._scene, seed=self._seed, food=self._food, learns=getattr(self, "inner", None) == "lift")

    def _features(self, obs: "liftcell.Observation") -> np.ndarray:
        f = np.full(self.n_features, np.nan) if obs.features.size != self.n_features else obs.features
        return np.clip(np.nan_to_num(f, nan=0.0), 0.0, FEATURE_MAX_MM).astype(np.float32)


class GraspEnv(_CellEnv):
    """One step = one control tick of the hold at the chosen desired force.

    Observation: the visual features (mm), ``F_g``, ``F̃_g`` (N) and the two distal pads'
    contacts, float32; with ``observe_texels=True`` also the six pads' 486 raw texels. The
    episode's initial force is ``initial_action`` (default: the middle one, where the outer
    loop starts); the first step comes on the tick the pads grip.
    """

    def __init__(self, scene: str, food: Optional[str] = None, continuous: bool = False, observe_texels: bool = False, initial_action: Optional[int] = None):
        super().__init__(scene, food, continuous)
        self.observe_texels = observe_texels
        self.initial_action = (self.n_actions - 1) // 2 if initial_action is None else int(initial_action)
        low = [0.0] * (self.n_features + 4) + [0.0] * (486 if observe_texels else 0)
        high = [FEATURE_MAX_MM] * self.n_features + [FORCE_MAX_N, FORCE_MAX_N, 1.0, 1.0] + [4095.0] * (486 if observe_texels else 0)
        self.observation_space = spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)

    def _observe(self, obs: "liftcell.Observation") -> np.ndarray:
        forces = np.clip([obs.grasp_force_n, obs.disturbance_n], 0.0, FORCE_MAX_N)
        parts = [self._features(obs), np.array([*forces, *obs.contacts], dtype=np.float32)]
        if self.observe_texels:
            parts.append(np.concatenate([t.reshape(-1) for t in obs.texels]).astype(np.float32))
        return np.concatenate(parts)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self._fresh(seed)
        initial = self.min_n + self.initial_action * (self.max_n - self.min_n) / (self.n_actions - 1)
        # An object the hand never grips (nothing between the fingers, vision failed) is no
        # episode to act in: the next object comes.
        for _ in range(100):
            obs, record = self._cell.reset(initial)
            if record is None:
                self._last = obs
                return self._observe(obs), {"features_mm": obs.features, "episode": obs.episode}
        raise RuntimeError("100 objects in a row were never gripped")

    def step(self, action):
        force, a = self.force_of(action)
        obs, record = self._cell.tick(force)
        self._last = obs
        terminated = record is not None and obs.fault is None
        truncated = obs.fault is not None
        lost = record is not None and not record["success"]
        if lost:
            reward = -1000.0
        else:
            f = self.learning["disturbance"]
            reward = 1.0 - 0.5 * (a / (self.n_actions - 1) + _bin(obs.disturbance_n, f) / (f["bins"] - 1))
        info = {
            "success": bool(record["success"]) if record else None,
            "grasp_force_n": obs.grasp_force_n,
            "desired_force_n": force,
            "min_force_n": record["min_force_n"] if record else obs.min_force_parallel_n,
            "damaged": bool(record["bruised"]) if record else None,
            "reason": record["reason"] if record else None,
            "phase": obs.phase,
        }
        return self._observe(obs), float(reward), terminated, truncated, info


class InitialForceEnv(_CellEnv):
    """One step = one whole episode: observe the object's visual features, choose the initial
    force, and hold: at that force (``inner="constant"``), or adapting it with LIFT's own inner
    loop, which learns across the episodes (``inner="lift"``); get the outer reward ``r0``.
    Every episode ends the Gymnasium episode (``terminated``); ``reset()`` brings the next
    object."""

    def __init__(self, scene: str, food: Optional[str] = None, inner: str = "constant"):
        if inner not in ("constant", "lift"):
            raise ValueError(f"inner={inner!r}: expected 'constant' or 'lift'")
        self.inner = inner
        super().__init__(scene, food, continuous=False)
        self.observation_space = spaces.Box(0.0, FEATURE_MAX_MM, shape=(self.n_features,), dtype=np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        self._fresh(seed)
        for _ in range(100):
            obs, record = self._cell.begin()
            if record is None:
                return self._features(obs), {"episode": obs.episode}
        raise RuntimeError("100 objects in a row ended before their features were known")

    def step(self, action):
        force, a = self.force_of(action)
        if self.inner == "lift":
            self._cell.choose_initial(int(a))
        for _ in range(100_000):
            obs, record = self._cell.advance() if self.inner == "lift" else self._cell.tick(force)
            if record is not None:
                break
        else:
            raise RuntimeError("the episode did not end within 100,000 ticks")
        success = bool(record["success"])
        reward = 1.0 - 0.5 * a / (self.n_actions - 1) if success else -10.0
        info = {"success": success, "reason": record["reason"], "mean_force_n": record["mean_force_n"], "min_force_n": record["min_force_n"], "damaged": bool(record["bruised"])}
        return self._features(obs), float(reward), obs.fault is None, obs.fault is not None, info


class GraspVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` Grasp-v0 cells stepped together in Rust, each on a thread of its own, the
    GIL released while they run; env ``i`` draws roll-out stream ``i`` of the seed. Autoreset
    is Gymnasium 1.x's default (next step): the step after an env's episode ended resets it
    (its action is ignored, reward 0) and returns the new episode's first observation."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(self, scene: str, num_envs: int = 2, food: Optional[str] = None, continuous: bool = False, observe_texels: bool = False, initial_action: Optional[int] = None):
        self._proto = GraspEnv(scene, food, continuous, observe_texels, initial_action)
        self.num_envs = int(num_envs)
        self.single_action_space = self._proto.action_space
        self.single_observation_space = self._proto.observation_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self._scene, self._food = self._proto._scene, self._proto._food
        self._cells = None
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        p = self._proto
        self._initial = p.min_n + p.initial_action * (p.max_n - p.min_n) / (p.n_actions - 1)

    def _observe_all(self, steps):
        return np.stack([self._proto._observe(liftcell.Observation.from_json(o)) for o, _ in steps])

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None or self._cells is None:
            self._cells = liftcell._liftcell.VecCell(self._scene, self.num_envs, seed=0 if seed is None else int(seed), food=self._food)
        steps = self._cells.step([(1, self._initial)] * self.num_envs)
        # An object never gripped is no episode to act in: those cells take the next one.
        for _ in range(100):
            again = [r is not None for _, r in steps]
            if not any(again):
                break
            fresh = self._cells.step([(1, self._initial) if a else (2, 0.0) for a in again])
            steps = [f if a else s for s, f, a in zip(steps, fresh, again)]
        self._needs_reset[:] = False
        return self._observe_all(steps), {}

    def step(self, actions):
        p = self._proto
        forces, indices = zip(*(p.force_of(a) for a in (actions if not p.continuous else np.asarray(actions).reshape(self.num_envs, -1))))
        commands = [(1, self._initial) if r else (0, f) for r, f in zip(self._needs_reset, forces)]
        steps = self._cells.step(commands)
        obs = self._observe_all(steps)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        d = p.learning["disturbance"]
        for i, ((o, record), (mode, _)) in enumerate(zip(steps, commands)):
            if mode == 1:
                # The reset step (a fresh object that never gripped is reset again next step).
                self._needs_reset[i] = record is not None
                continue
            fault = json.loads(o)["fault"]
            if record is not None:
                rec = json.loads(record)
                terminated[i], truncated[i] = fault is None, fault is not None
                rewards[i] = -1000.0 if not rec["success"] else 1.0 - 0.5 * (indices[i] / (p.n_actions - 1) + _bin(json.loads(o)["disturbance_n"], d) / (d["bins"] - 1))
                self._needs_reset[i] = True
            else:
                rewards[i] = 1.0 - 0.5 * (indices[i] / (p.n_actions - 1) + _bin(json.loads(o)["disturbance_n"], d) / (d["bins"] - 1))
        return obs, rewards, terminated, truncated, {}


gym.register(id="liftcell/Grasp-v0", entry_point="liftcell.envs:GraspEnv")
gym.register(id="liftcell/InitialForce-v0", entry_point="liftcell.envs:InitialForceEnv")
