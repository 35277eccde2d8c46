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
import numbers
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

import liftcell


from liftcell import _liftcell

#: Bounds of the observations: a visual feature (mm) and a force (N) never exceed these.
FEATURE_MAX_MM = float(_liftcell.FEATURE_MAX_MM)
FORCE_MAX_N = float(_liftcell.FORCE_MAX_N)


class _FoodEnv(gym.Env):
    """What both environments share: the scene, its food type's force actions and features."""

    metadata = {"render_modes": []}

    def __init__(self, scene: str, food: Optional[str] = None):
        self._scene = liftcell.load_scene(scene)
        self._food = food or self._scene.food_types[0]
        learning, self.max_force_n = self._scene.learning_json(self._food)
        self.learning = json.loads(learning)
        a = self.learning["actions"]
        self.n_actions, self.min_n, self.max_n = a["n"], a["min_n"], a["max_n"]
        self.n_features = len(self.learning["features"])


def _grasp_spaces(env: _FoodEnv, continuous: bool, observe_texels: bool):
    """Grasp-v0's action and observation spaces."""
    action = spaces.Box(env.min_n, env.max_n, shape=(1,), dtype=np.float32) if continuous else spaces.Discrete(env.n_actions)
    texels = _liftcell.TEXELS if observe_texels else 0
    low = [0.0] * (env.n_features + 4 + texels)
    high = [FEATURE_MAX_MM] * env.n_features + [FORCE_MAX_N, FORCE_MAX_N, 1.0, 1.0] + [4095.0] * texels
    return action, spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)


class GraspEnv(_FoodEnv):
    """One step = one control tick of the hold at the chosen desired force.

    Observation: the visual features (mm), ``F_g``, ``F̃_g`` (N) and the two distal pads'
    contacts, float32; with ``observe_texels=True`` also the six pads' 486 raw texels. The
    episode's initial force is ``initial_action`` (default: the middle one, where the outer
    loop starts); the first step comes on the tick the pads grip. An object the hand never
    grips (nothing between the fingers, vision failed) is no episode to act in: ``reset``
    goes on to the next one. The cell, the reward and the episode's end are computed in Rust
    (the engine of ``GraspVectorEnv`` with one cell).
    """

    def __init__(self, scene: str, food: Optional[str] = None, continuous: bool = False, observe_texels: bool = False, initial_action: Optional[int] = None):
        super().__init__(scene, food)
        self.continuous, self.observe_texels = continuous, observe_texels
        # None: the middle action, where the outer loop starts (chosen in Rust).
        self.initial_action = None if initial_action is None else int(initial_action)
        self.action_space, self.observation_space = _grasp_spaces(self, continuous, observe_texels)
        self._cells = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None or self._cells is None:
            s = 0 if seed is None else int(seed)
            self._cells = _liftcell.GraspVec(self._scene, 1, seed=s, food=self._food, continuous=self.continuous, observe_texels=self.observe_texels, initial_action=self.initial_action)
        obs, info = self._cells.reset()
        return obs[0], {"episode": int(info["episode"][0])}

    def step(self, action):
        obs, rewards, terminated, truncated, info = self._cells.step(action)
        ended = "success" in info
        min_force = float(info["min_force_n"][0])
        return obs[0], float(rewards[0]), bool(terminated[0]), bool(truncated[0]), {
            "success": bool(info["success"][0]) if ended else None,
            "grasp_force_n": float(info["grasp_force_n"][0]),
            "desired_force_n": float(info["desired_force_n"][0]),
            "min_force_n": min_force if np.isfinite(min_force) else None,
            "damaged": bool(info["damaged"][0]) if ended else None,
            "reason": info["reason"][0] if ended else None,
        }


class InitialForceEnv(_FoodEnv):
    """One step = one whole episode: observe the object's visual features, choose the initial
    force, and hold: at that force (``inner="constant"``), or adapting it with LIFT's own inner
    loop, which learns across the episodes (``inner="lift"``); get the outer reward ``r0``.
    Every episode ends the Gymnasium episode (``terminated``); ``reset()`` brings the next
    object."""

    def __init__(self, scene: str, food: Optional[str] = None, inner: str = "constant"):
        if inner not in ("constant", "lift"):
            raise ValueError(f"inner={inner!r}: expected 'constant' or 'lift'")
        super().__init__(scene, food)
        self.inner = inner
        self.action_space = spaces.Discrete(self.n_actions)
        self.observation_space = spaces.Box(0.0, FEATURE_MAX_MM, shape=(self.n_features,), dtype=np.float32)
        self._cell: Optional[liftcell.Cell] = None

    def _features(self, obs: "liftcell.Observation") -> np.ndarray:
        f = obs.features if obs.features.size == self.n_features else np.zeros(self.n_features)
        return np.clip(np.nan_to_num(f, nan=0.0), 0.0, FEATURE_MAX_MM).astype(np.float32)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None or self._cell is None:
            self._cell = liftcell.Cell(self._scene, seed=0 if seed is None else int(seed), food=self._food, learns=self.inner == "lift")
        for _ in range(100):
            obs, record = self._cell.begin()
            if record is None:
                return self._features(obs), {"episode": obs.episode}
        raise RuntimeError("100 objects in a row ended before their features were known")

    def step(self, action):
        a = int(action)
        force = self._cell.action_force(a)
        if self.inner == "lift":
            self._cell.choose_initial(a)
        for _ in range(100_000):
            obs, record = self._cell.advance() if self.inner == "lift" else self._cell.tick(force)
            if record is not None:
                break
        else:
            raise RuntimeError("the episode did not end within 100,000 ticks")
        success = bool(record["success"])
        reward = 1.0 - 0.5 * a / (self.n_actions - 1) if success else _liftcell.OUTER_FAILURE_REWARD
        info = {"success": success, "reason": record["reason"], "mean_force_n": record["mean_force_n"], "min_force_n": record["min_force_n"], "damaged": bool(record["bruised"])}
        return self._features(obs), float(reward), obs.fault is None, obs.fault is not None, info


def _count(name: str, value) -> int:
    """A count given from Python: an integer (``1.5`` is not two envs, nor one)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)


class GraspVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` Grasp-v0 cells stepped together in Rust, each on a thread of its own, the
    GIL released while they run; env ``i`` draws roll-out stream ``i`` of the seed. One
    ``step`` is one call into Rust, which computes the observations, rewards and ends and
    hands back numpy arrays. Autoreset is Gymnasium 1.x's default (next step): the step after
    an env's episode ended resets it (its action is ignored, reward 0) and returns the new
    episode's first observation. ``info`` holds ``grasp_force_n``, ``desired_force_n`` and
    ``min_force_n`` every step, and ``success``, ``damaged``, ``reason`` for the envs whose
    episode ended (each with its ``_key`` mask).

    ``step`` is a barrier: it returns when every env has stepped, so a step in which one env
    resets (the next object's vision and the hand closing on it, tens of control ticks) keeps
    the others waiting. The asynchronous interface (``async_reset``, ``send``, ``recv``, as
    EnvPool's) does not wait: ``recv`` returns the first ``batch_size`` envs to finish, with
    ``info["env_id"]``. Each env's trajectory depends only on its own actions, so it is the
    same either way; which envs come back together depends on timing. ``threads``: the
    threads that step the cells (default one per core)."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        scene: str,
        num_envs: int = 2,
        food: Optional[str] = None,
        continuous: bool = False,
        observe_texels: bool = False,
        initial_action: Optional[int] = None,
        batch_size: Optional[int] = None,
        threads: Optional[int] = None,
    ):
        self._proto = GraspEnv(scene, food, continuous, observe_texels, initial_action)
        self.num_envs = _count("num_envs", num_envs)
        self.batch_size = self.num_envs if batch_size is None else _count("batch_size", batch_size)
        if not 1 <= self.batch_size <= self.num_envs:
            raise ValueError(f"batch_size {self.batch_size} is outside 1..{self.num_envs}")
        self._threads = threads
        self.single_action_space = self._proto.action_space
        self.single_observation_space = self._proto.observation_space
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self._scene, self._food = self._proto._scene, self._proto._food
        self._cells = None

    def _make(self, seed: Optional[int]) -> None:
        p = self._proto
        s = 0 if seed is None else int(seed)
        self._cells = _liftcell.GraspVec(self._scene, self.num_envs, seed=s, food=self._food, continuous=p.continuous, observe_texels=p.observe_texels, initial_action=p.initial_action, threads=self._threads)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None or self._cells is None:
            self._make(seed)
        return self._cells.reset()

    def step(self, actions):
        return self._started().step(actions)

    def _started(self):
        if self._cells is None:
            raise gym.error.ResetNeeded("call reset() (or async_reset()) before stepping the envs")
        return self._cells

    # The asynchronous interface, as EnvPool's: `send` gives some envs their actions and
    # returns at once, `recv` gives the first `batch_size` envs to finish, with
    # `info["env_id"]`, so the envs that are ready step on while another resets.

    def async_reset(self, *, seed: Optional[int] = None) -> None:
        """Starts every env's episode (as ``reset``) without waiting; ``recv`` gives the first
        observations as they come."""
        if seed is not None or self._cells is None:
            self._make(seed)
        self._cells.async_reset()

    def send(self, actions, env_id=None) -> None:
        """Gives the envs ``env_id`` (default all) their actions and returns at once. An env
        whose last step has not been received is refused (``ValueError``), as is a bad
        action, and then no env moves. The step after an env's episode ended resets it."""
        self._started().send(actions, env_id)

    def recv(self):
        """The first ``batch_size`` envs to finish, in the order they finished:
        ``(observations, rewards, terminated, truncated, info)``, ``info["env_id"]`` the envs."""
        return self._started().recv(self.batch_size)

    @property
    def last_timing(self):
        """The last step's ``(wall s of the cells' parallel part, s of the slowest cell's own
        work)``."""
        return self._started().last_timing


gym.register(id="liftcell/Grasp-v0", entry_point="liftcell.envs:GraspEnv")
gym.register(id="liftcell/InitialForce-v0", entry_point="liftcell.envs:InitialForceEnv")
