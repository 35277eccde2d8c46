"""A study over a real local Ray cluster on 127.0.0.1: a head and a second worker node started
with `ray start`. Tasks run on both nodes, the merged study equals the one run whole, and a
worker killed mid-study is retried by Ray with the same final result."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

# Installed by python/requirements-test.txt: a missing Ray is a failure, never a skip.
import ray  # noqa: E402

import liftcell  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FAST = str(ROOT / "tests" / "scenes" / "lettuce_fast.ron")
RAY = str(Path(sys.executable).parent / "ray")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    port = free_port()
    temp = tmp_path_factory.mktemp("ray")
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    common = ["--num-cpus=1", "--disable-usage-stats", "--include-dashboard=false"]
    subprocess.run([RAY, "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", f"--temp-dir={temp}", *common], check=True, env=env, capture_output=True)
    try:
        subprocess.run([RAY, "start", f"--address=127.0.0.1:{port}", "--node-ip-address=127.0.0.1", *common[:2]], check=True, env=env, capture_output=True)
        address = f"127.0.0.1:{port}"
        ray.init(address=address, log_to_driver=False)
        deadline = time.time() + 60
        while len([n for n in ray.nodes() if n["Alive"]]) < 2 and time.time() < deadline:
            time.sleep(0.5)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2, "the second node did not join"
        yield address
    finally:
        ray.shutdown()
        subprocess.run([RAY, "stop", "--force"], env=env, capture_output=True)


def test_a_study_over_two_nodes_equals_the_study_run_whole(cluster, tmp_path):
    import liftcell.ray as lray

    study = lray.run_study(FAST, algorithms=["lift"], rollouts=4, episodes=15, seed=21, out=str(tmp_path / "ray"), address=cluster)
    placement = study["lift"]["placement"]
    assert sorted(p["rollout"] for p in placement) == [0, 1, 2, 3]
    assert len({p["node"] for p in placement}) == 2, f"tasks ran on one node only: {placement}"
    whole = liftcell.run(FAST, algorithm="lift", rollouts=4, episodes=15, seed=21, out=tmp_path / "whole")
    assert (tmp_path / "whole" / "episodes.csv").read_bytes() == (tmp_path / "ray" / "lift" / "episodes.csv").read_bytes()
    merged = dict(study["lift"])
    for d in (merged, whole):
        d.pop("wall_s", None)
    merged.pop("placement")
    assert merged == whole


def test_a_worker_killed_mid_study_is_retried_with_the_same_result(cluster, tmp_path):
    import liftcell.ray as lray

    out = tmp_path / "ray"
    result = {}

    def study():
        result["study"] = lray.run_study(FAST, algorithms=["lift"], rollouts=2, episodes=40, seed=5, out=str(out), address=cluster)

    t = threading.Thread(target=study)
    t.start()
    pid_file = out / "shards" / "lift" / "rollout-1.pid"
    deadline = time.time() + 120
    while not pid_file.exists() and time.time() < deadline:
        time.sleep(0.05)
    assert pid_file.exists(), "roll-out 1 never started"
    time.sleep(0.3)
    killed = int(pid_file.read_text())
    os.kill(killed, signal.SIGKILL)
    t.join(timeout=300)
    assert not t.is_alive()
    placement = result["study"]["lift"]["placement"]
    assert next(p for p in placement if p["rollout"] == 1)["pid"] != killed, "roll-out 1 was not retried in a new worker"
    liftcell.run(FAST, algorithm="lift", rollouts=2, episodes=40, seed=5, out=tmp_path / "whole")
    assert (tmp_path / "whole" / "episodes.csv").read_bytes() == (out / "lift" / "episodes.csv").read_bytes()
