"""liftcell from Python: robot cells that learn to grasp deformable food with the least force
that still holds it (LIFT).

* ``load_scene(path)`` reads and checks a RON scene as ``liftcell check`` does (a broken one
  raises ``SceneError`` with every ``file:line:col`` line);
* ``Cell(scene, seed=…, rollout=…)`` is one roll-out's cell, stepped one control tick at a time
  with ``reset(initial_force)`` and ``tick(desired_force)``, observations as numpy arrays;
* ``run(scene, …)`` is ``liftcell run`` (the same files; the summary as a dict), ``merge`` puts
  the shards of a study (``rollout_range=(a, b)``) together, ``load_episodes(dir)`` reads a
  run's ``episodes.csv``;
* the Gymnasium environments ``liftcell/Grasp-v0`` and ``liftcell/InitialForce-v0`` are
  registered on import (``liftcell.envs``).
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from . import _liftcell
from ._liftcell import Scene, SceneError

__all__ = ["Cell", "GraspVectorEnv", "Observation", "Scene", "SceneError", "arm", "load_episodes", "load_scene", "merge", "run", "vision"]

PathLike = Union[str, "os.PathLike[str]"]

#: Texel grids of the six pads, (rows along the finger, columns across), DSA matrix order.
PAD_SHAPES = [(14, 6), (13, 6), (14, 6), (13, 6), (14, 6), (13, 6)]


def load_scene(path: PathLike) -> Scene:
    """Reads and checks a scene file (its includes, values, backend, food types and plugins)."""
    return _liftcell.load_scene(os.fspath(path))


def _scene(scene: Union[Scene, PathLike]) -> Scene:
    return scene if isinstance(scene, Scene) else load_scene(scene)


@dataclass
class Observation:
    """The cell after a tick. Forces in N, angles in rad; ``texels`` holds the six pads' raw
    12-bit readings in their real grids (14 × 6 proximal, 13 × 6 distal, ``uint16``)."""

    episode: int
    features: np.ndarray
    desired_force_n: float
    grasp_force_n: float
    disturbance_n: float
    left_force_n: float
    right_force_n: float
    contacts: np.ndarray
    texels: Tuple[np.ndarray, ...]
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    phase: str
    loaded: bool
    peak_pressure_kpa: float
    min_force_parallel_n: Optional[float]
    fault: Optional[str]



def _step(step: Tuple[dict, Optional[dict]]) -> Tuple[Observation, Optional[dict]]:
    """The extension's `(state, record or None)` as an `Observation` and a dict."""
    state, record = step
    return Observation(**state), record


class Cell:
    """One roll-out's cell on the scene's backend, feeding one food type.

    ``reset(initial_force)`` starts the next episode and runs it until the pads grip (or the
    episode ends without a grip); ``tick(force)`` is one control tick of the hold at that
    desired force. Both return ``(Observation, record)``, ``record`` the finished episode's
    row of ``episodes.csv`` as a dict once it has ended, else ``None``."""

    def __init__(self, scene: Union[Scene, PathLike], seed: int = 0, rollout: int = 0, food: Optional[str] = None, episodes: int = 1_000_000, learns: bool = False):
        self.scene = _scene(scene)
        self.food = food or self.scene.food_types[0]
        self._cell = _liftcell.Cell(self.scene, seed=seed, rollout=rollout, food=self.food, episodes=episodes, learns=learns)
        learning, self.max_force_n = self.scene.learning_json(self.food)
        self.learning = json.loads(learning)

    def reset(self, initial_force: Optional[float] = None) -> Tuple[Observation, Optional[dict]]:
        """Starts the next episode at ``initial_force`` N (default: the middle force action's,
        where the outer loop starts) and runs it until the pads grip."""
        return _step(self._cell.reset(None if initial_force is None else float(initial_force)))

    def action_force(self, a: int) -> float:
        """The desired force (N) of force action ``a`` (``ValueError`` outside ``0..a_n``)."""
        return self._cell.action_force(int(a))

    def begin(self) -> Tuple[Observation, Optional[dict]]:
        """Starts the next episode and runs it until its object's features are known (the hand
        closing, no force applied yet); the next ``tick``'s force is the episode's initial one."""
        return _step(self._cell.begin())

    def choose_initial(self, a0: int) -> float:
        """With ``learns=True`` (the cell's own LIFT learner holds the force): this episode's
        initial action is ``a0``, from which the inner loop adapts; returns its force, N."""
        return self._cell.choose_initial(int(a0))

    def advance(self) -> Tuple[Observation, Optional[dict]]:
        """With ``learns=True``: one control tick at the force LIFT's inner loop picks."""
        return _step(self._cell.advance())

    def tick(self, force: float) -> Tuple[Observation, Optional[dict]]:
        return _step(self._cell.tick(float(force)))


def run(
    scene: Union[Scene, PathLike],
    algorithm: Optional[str] = None,
    rollouts: Optional[int] = None,
    episodes: Optional[int] = None,
    seed: Optional[int] = None,
    out: PathLike = "results",
    rollout_range: Optional[Tuple[int, int]] = None,
    record: Optional[PathLike] = None,
    record_episodes: Optional[Sequence[int]] = None,
    force: bool = False,
) -> dict:
    """``liftcell run``: writes episodes.csv, summary.json, learners/ and the plots into
    ``out`` and returns the summary. ``rollout_range=(a, b)`` runs roll-outs a..b−1 only (a
    shard; ``merge`` puts shards together); ``record`` records a one-roll-out study as
    ``run --record`` does (``record_episodes``: only these episodes of roll-out 0, in a run of
    any size). Every value goes through the CLI's checks: ``ValueError`` with the CLI's
    message. An ``out`` that holds another run is refused unless ``force=True``."""
    rec = None if record is None else os.fspath(record)
    eps = None if record_episodes is None else [int(e) for e in record_episodes]
    return json.loads(_liftcell.run(_scene(scene), algorithm, rollouts, episodes, seed, os.fspath(out), rollout_range, rec, eps, bool(force)))


def merge(shards, out: PathLike, force: bool = False) -> dict:
    """``liftcell merge``: the shards' folders into the whole study's files in ``out`` (one
    that holds another run is refused unless ``force=True``)."""
    return json.loads(_liftcell.merge([os.fspath(s) for s in shards], os.fspath(out), bool(force)))


def load_episodes(directory: PathLike) -> Any:
    """A run's ``episodes.csv``: a pandas DataFrame where pandas is installed, else a list of
    dicts (numbers as floats, empty cells as None)."""
    path = Path(directory) / "episodes.csv"
    try:
        import pandas
    except ImportError:
        pandas = None
    if pandas is not None:
        return pandas.read_csv(path)
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))

    def value(v: str) -> Any:
        if v == "":
            return None
        try:
            return float(v)
        except ValueError:
            return v

    return [{k: value(v) for k, v in r.items()} for r in rows]


from . import arm, envs, vision  # noqa: E402  (envs registers the environments)
from .envs import GraspVectorEnv  # noqa: E402
