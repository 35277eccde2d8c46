"""Studies over a Ray cluster: each roll-out of each algorithm is a Ray task that runs the
roll-out as a shard of the study (``liftcell.run(..., rollout_range=(r, r + 1))``) into a
folder every node can reach; the driver then merges them (``liftcell.merge``), which gives
the files the study run whole gives. Ray retries a task whose worker died, and a roll-out is
a seeded stream, so a retried roll-out gives the same result.

    import liftcell.ray
    summaries = liftcell.ray.run_study("scenes/lettuce_sim.ron", algorithms=["lift"], out="results/ray",
                                       address="auto")
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import Dict, Iterable, Optional, Sequence

import ray

import liftcell


@ray.remote(max_retries=3)
def _rollout(scene: str, algorithm: str, rollouts: int, episodes: int, seed: int, rollout: int, out: str) -> dict:
    """One roll-out of a study, as a shard into `out`; returns where it ran. Leaves its process
    id in `out.pid` while it runs (what a test kills to see Ray retry it)."""
    # A retry after a killed worker starts the shard's folder afresh.
    shutil.rmtree(out, ignore_errors=True)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out + ".pid").write_text(str(os.getpid()))
    liftcell.run(scene, algorithm=algorithm, rollouts=rollouts, episodes=episodes, seed=seed, out=out, rollout_range=(rollout, rollout + 1))
    return {"rollout": rollout, "node": ray.get_runtime_context().get_node_id(), "pid": os.getpid()}


def run_study(
    scene: str,
    algorithms: Sequence[str] = ("lift",),
    rollouts: Optional[int] = None,
    episodes: Optional[int] = None,
    seed: Optional[int] = None,
    out: str = "results/ray",
    address: Optional[str] = None,
) -> Dict[str, dict]:
    """Runs each roll-out of each algorithm as a Ray task and merges them into
    ``out/ALGORITHM/`` (what ``liftcell run`` writes for the whole study). ``address``: the
    cluster (``"auto"``, ``"127.0.0.1:6379"``); None starts a local Ray. ``out`` must be a
    folder every node can write (a shared file system on a real cluster). Returns each
    algorithm's summary, with ``"placement"``: where each roll-out ran."""
    s = liftcell.load_scene(scene)
    r_default, e_default, s_default = s.experiment
    rollouts, episodes = rollouts or r_default, episodes or e_default
    seed = s_default if seed is None else seed
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    out_dir = Path(out).resolve()
    scene_path = str(Path(scene).resolve())
    results = {}
    for algorithm in algorithms:
        shards = [out_dir / "shards" / algorithm / f"rollout-{r}" for r in range(rollouts)]
        # Spread over the nodes: a roll-out is seconds to minutes of one core's work.
        task = _rollout.options(scheduling_strategy="SPREAD")
        tasks = [task.remote(scene_path, algorithm, rollouts, episodes, seed, r, str(d)) for r, d in enumerate(shards)]
        placement = ray.get(tasks)
        summary = liftcell.merge(shards, out_dir / algorithm)
        summary["placement"] = placement
        results[algorithm] = summary
    return results


def nodes() -> Iterable[str]:
    """The alive nodes' ids of the connected cluster."""
    return [n["NodeID"] for n in ray.nodes() if n.get("Alive")]
