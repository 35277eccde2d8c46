"""The cell on ROS 2 against an independent DDS implementation (Eclipse Cyclone DDS).

Run inside the network namespace that tests/ros2/run.sh makes (DDS discovers by multicast;
nothing here touches the machine's own interfaces). LIFTCELL_BIN is a `--features ros2`
build of liftcell.
"""
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import peer  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("LIFTCELL_BIN", str(ROOT / "target/release/liftcell"))
SCENE = "tests/scenes/ros2_camera_sim.ron"
DOMAIN = 42


def in_namespace():
    """The test's own network namespace: a veth pair and no other interface."""
    with open("/proc/self/net/dev") as f:
        names = [line.split(":")[0].strip() for line in f.readlines()[2:]]
    return "v0" in names and all(n in ("lo", "v0", "v1") for n in names)


@pytest.fixture(autouse=True)
def _namespace():
    assert in_namespace(), "run these tests through tests/ros2/run.sh: DDS must stay inside a network namespace of its own"


class Ran:
    """A finished cell process: exit status, output and its peak resident memory."""

    def __init__(self, returncode, stdout, stderr, peak_mb):
        self.returncode, self.stdout, self.stderr, self.peak_mb = returncode, stdout, stderr, peak_mb


def run_cell(tmp, *extra, episodes=3, scene=SCENE):
    out, rec = tmp / "out", tmp / "rec"
    args = [BIN, "run", scene, "--episodes", str(episodes), "--out", str(out), "--record", str(rec), "--no-checkpoints", *extra]
    p = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    peak = 0.0
    started = time.monotonic()
    # The process's own high-water mark (VmHWM), read while it runs.
    while p.poll() is None and time.monotonic() - started < 240:
        try:
            for line in open(f"/proc/{p.pid}/status"):
                if line.startswith("VmHWM:"):
                    peak = max(peak, int(line.split()[1]) / 1024.0)
        except OSError:
            pass
        time.sleep(0.05)
    if p.poll() is None:
        p.kill()
    stdout, stderr = p.communicate()
    print(f"liftcell run {scene}: exit {p.returncode}, peak resident memory {peak:.0f} MB")
    return Ran(p.returncode, stdout, stderr, peak), out, rec


def episodes_csv(out):
    with open(out / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def ticks(rec):
    with open(rec / "ticks.jsonl") as f:
        return [json.loads(line) for line in f if line.strip()]


@pytest.mark.parametrize("reliable,mode", [(False, "good"), (True, "float")], ids=["best-effort-16UC1", "reliable-32FC1"])
def test_the_cell_measures_a_cyclone_cameras_object_and_its_live_topics_match_the_recording(tmp_path, reliable, mode):
    cam = peer.Camera(DOMAIN, mode=mode, reliable=reliable).start()
    watch = peer.Watcher(DOMAIN).start()
    try:
        p, out, rec = run_cell(tmp_path)
        time.sleep(1.0)
    finally:
        cam.stop()
        watch.stop()
    assert p.returncode == 0, p.stderr
    assert "panicked" not in p.stderr
    rows = episodes_csv(out)
    assert len(rows) == 3
    # The features the cell measured from the peer's frames: the known box, 140 × 70 mm.
    for r in rows:
        assert abs(float(r["l_a_mm"]) - peer.BOX_MM[0]) < 5.0, r
        assert abs(float(r["w_a_mm"]) - peer.BOX_MM[1]) < 5.0, r
    # The cell asked for a reference and then an object frame per episode, in order.
    asked = [q.split()[0] for q in cam.requests]
    assert asked[:6] == ["reference", "object"] * 3, cam.requests
    # The frames' stamps are in the recording: the reference before the object, both recent.
    placed = [t for t in ticks(rec) if t.get("frame_stamps_ns")]
    assert len(placed) == 3
    for t in placed:
        ref, obj = t["frame_stamps_ns"]
        assert 0 < ref < obj and abs(obj / 1e9 - time.time()) < 600
    # Live topics against the recording of the same run.
    recorded = ticks(rec)
    positions = {tuple(t["position_rad"]) for t in recorded}
    js = watch.got["joint_states"]
    assert len(js) > 0.5 * len(recorded), (len(js), len(recorded))
    assert all(tuple(s.position) in positions for s in js)
    assert len(js[0].name) == 7 and js[0].name[0], js[0].name
    pads = {tuple(t["pads"][1]) for t in recorded}
    assert watch.got["pad1"] and all(tuple(s.data) in pads for s in watch.got["pad1"])
    assert {s.data for s in watch.got["phase"]} <= {"Idle", "Closing", "Holding", "Opening"}, "no approach without an arm"
    assert watch.got["tf"] and any(t.child_frame_id == "object" for t in watch.got["tf"][-1].transforms)
    # One message per episode: episodes.csv's header and row.
    with open(out / "episodes.csv") as f:
        lines = f.read().splitlines()
    got = [s.data.split("\n") for s in watch.got["episode"]]
    assert [g[1] for g in got] == lines[1:], got
    assert all(g[0] == lines[0] for g in got)
    # The frames the cell used, published back: the peer's box.
    assert watch.got["depth"], "no /camera/depth/image_raw"
    # A fixed-frame cell has no arm to publish.
    assert not watch.got["arm_joint_states"]


UR5E_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def test_the_pick_and_place_cell_publishes_its_arm_live(tmp_path):
    watch = peer.Watcher(DOMAIN).start()
    try:
        # Six episodes: enough ticks get through the queue on a fast machine too (below).
        p, out, rec = run_cell(tmp_path, episodes=6, scene="tests/scenes/ros2_live_arm.ron")
        time.sleep(1.0)
    finally:
        watch.stop()
    assert p.returncode == 0, p.stderr
    recorded = [t for t in ticks(rec) if t.get("arm")]
    arm = watch.got["arm_joint_states"]
    # How many of the ticks reach the peer depends on the machine: the simulation runs far
    # faster than real time, and the bridge drops the ticks its queue cannot hold rather than
    # slow the cell (docs/ros2.md). Half of them was the bar until the camera got faster; a
    # fresh CI run then saw 114 of 468, another only 29 distinct poses of three episodes. What
    # must hold is that the arm's states come, each one of the recording's, and that they
    # follow the arm as it moves (below).
    assert len(arm) >= 50, (len(arm), len(recorded))
    assert all(list(s.name) == UR5E_JOINTS for s in arm)
    # Every state published is one the recording of the same run holds, and the arm moved.
    positions = {tuple(t["arm"]["position_rad"]) for t in recorded}
    assert all(tuple(s.position) in positions for s in arm)
    assert len({tuple(s.position) for s in arm}) >= 20
    frames = [tr.child_frame_id for m in watch.got["tf"] for tr in m.transforms]
    assert "tool0" in frames and "base_link" in frames and "palm" in frames
    # The arm's own phase is in the recording; live, only the phases of ticks that got through
    # the queue are (the first approach may pass before the peer is matched, the later ones
    # while the queue is full), so the live phases are checked against the recorded ones.
    recorded_phases = {t["phase"] for t in recorded}
    live_phases = {s.data for s in watch.got["phase"]}
    assert "Approaching" in recorded_phases, recorded_phases
    assert live_phases and live_phases <= recorded_phases | {"Idle"}, (live_phases, recorded_phases)


BAD = {
    "rgb8": "`rgb8` is not a depth encoding",
    "mismatch": "its CameraInfo says 320×240",
    "zero": "not one pixel holds a valid depth",
    "nan": "not one pixel holds a valid depth",
    "noinfo": "no CameraInfo has arrived",
    "laggy": "older than max_age_s",
}


@pytest.mark.parametrize("mode", list(BAD))
def test_a_bad_frame_is_a_clear_fault_with_bounded_memory_and_no_panic(tmp_path, mode):
    cam = peer.Camera(DOMAIN, mode=mode).start()
    try:
        started = time.monotonic()
        p, out, _ = run_cell(tmp_path, episodes=2)
        took = time.monotonic() - started
    finally:
        cam.stop()
    assert "panicked" not in p.stderr, p.stderr
    assert (out / "summary.json").is_file(), p.stderr
    summary = json.loads((out / "summary.json").read_text())
    why = " ".join(reason for _, reason in summary["stopped"])
    assert "camera lost" in why and BAD[mode] in why, (why, p.stderr)
    assert took < 120, took
    assert p.peak_mb < 1500, p.peak_mb


def test_a_100_mb_frame_is_never_taken_and_memory_stays_bounded(tmp_path):
    # Python takes ~10 s to send one 100 MB frame; the patient scene waits 30 s for one. The
    # DDS layer does not hand such a sample on (and the cell's decoder refuses more than
    # 64 MiB before it copies a pixel: plugins/ros2/src/msgs.rs): the cell sees no frame and
    # says so within the scene's timeout, with bounded memory and without a panic.
    cam = peer.Camera(DOMAIN, mode="huge", rate_hz=1.0).start()
    try:
        started = time.monotonic()
        p, out, _ = run_cell(tmp_path, episodes=2, scene="tests/scenes/ros2_camera_patient.ron")
        took = time.monotonic() - started
    finally:
        sent = cam.published
        cam.stop()
    assert sent >= 1, "the peer sent no 100 MB frame while the cell waited"
    assert p.returncode != 0
    assert "panicked" not in p.stderr, p.stderr
    assert "no frame arrived on /camera/depth/image_rect_raw" in p.stderr or "byte bound" in p.stderr, p.stderr
    assert not (out / "episodes.csv").exists()
    assert took < 90, took
    assert p.peak_mb < 1500, p.peak_mb


def test_a_one_kilohertz_camera_is_measured_with_bounded_memory(tmp_path):
    cam = peer.Camera(DOMAIN, mode="small", rate_hz=1000.0).start()
    started = time.monotonic()
    try:
        p, out, _ = run_cell(tmp_path, episodes=2)
    finally:
        took = time.monotonic() - started
        cam.stop()
    assert p.returncode == 0, p.stderr
    rows = episodes_csv(out)
    assert len(rows) == 2 and all(abs(float(r["l_a_mm"]) - 140.0) < 12.0 for r in rows), rows
    # The peer aims at 1 kHz; on a busy 2-core machine it reaches a few hundred Hz.
    assert cam.published / took > 200, (cam.published, took)
    assert p.peak_mb < 1500, p.peak_mb


def test_a_camera_that_stops_mid_study_ends_it_as_a_fault_and_keeps_what_was_done(tmp_path):
    # Silent after the 3rd request: episode 0 has both frames, episode 1 its reference only.
    cam = peer.Camera(DOMAIN, mode="good", stop_after=3).start()
    try:
        started = time.monotonic()
        p, out, _ = run_cell(tmp_path, episodes=4)
        took = time.monotonic() - started
    finally:
        cam.stop()
    assert "panicked" not in p.stderr
    rows = episodes_csv(out)
    assert rows[0]["reason"] not in ("link_lost", "fault"), rows[0]
    assert rows[-1]["reason"] == "link_lost", rows
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] and "camera lost" in summary["stopped"][0][1]
    assert (out / "learners" / "rollout-0.json").is_file()
    assert took < 60, took


def test_the_real_world_experiment_runs_with_vision_against_the_emulator_and_its_camera_node(tmp_path):
    # The SDH backend (the emulator behind it) with its depth frames from the emulator's
    # camera node over ROS 2, and the cell live: the domain from ROS_DOMAIN_ID, as the ROS 2
    # tools read it.
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), RUST_BACKTRACE="0")
    emulator = subprocess.Popen(
        [BIN, "sdh-emulator", "--scene", "scenes/courgette_sim.ron", "--lockstep", "--ros2-camera"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    watch = peer.Watcher(DOMAIN).start()
    out = tmp_path / "out"
    try:
        time.sleep(1.0)
        p = subprocess.run(
            [BIN, "run", "scenes/courgette_real_vision.ron", "--episodes", "4", "--out", str(out), "--no-checkpoints"],
            cwd=ROOT, env=env, capture_output=True, text=True, timeout=240,
        )
        time.sleep(1.0)
    finally:
        watch.stop()
        emulator.kill()
        emulator.communicate()
    assert p.returncode == 0, p.stderr
    rows = episodes_csv(out)
    assert len(rows) == 12, len(rows)  # the scene's 3 roll-outs
    # The courgettes measured from the frames that came over ROS 2: 215–250 × 45–55 mm.
    for r in rows:
        assert 200.0 < float(r["l_a_mm"]) < 262.0 and 40.0 < float(r["w_a_mm"]) < 60.0, r
    assert watch.got["joint_states"] and len(watch.got["joint_states"][0].name) == 7
    with open(out / "episodes.csv") as f:
        lines = f.read().splitlines()
    assert sorted(s.data.split("\n")[1] for s in watch.got["episode"]) == sorted(lines[1:])


def test_a_person_at_the_cell_is_asked_to_clear_the_support_before_each_reference_frame(tmp_path):
    # `operator: Manual`: before each reference frame the camera source asks the person to
    # clear the support, then the hand backend asks for the object; each waits for Enter.
    # The person here answers twice, then walks away (stdin closes): a clean fault.
    env = dict(os.environ, RUST_BACKTRACE="0")
    emulator = subprocess.Popen(
        [BIN, "sdh-emulator", "--scene", "scenes/courgette_sim.ron", "--lockstep", "--ros2-camera", "--camera-domain", str(DOMAIN)],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    out = tmp_path / "out"
    try:
        time.sleep(1.0)
        p = subprocess.run(
            [BIN, "run", "tests/scenes/ros2_manual.ron", "--out", str(out), "--no-checkpoints"],
            cwd=ROOT, env=env, input="\n\n", capture_output=True, text=True, timeout=120,
        )
    finally:
        emulator.kill()
        emulator.communicate()
    clear = p.stderr.find("take everything off the support")
    place = p.stderr.find("place a courgette")
    assert 0 <= clear < place, p.stderr
    assert "panicked" not in p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert any("operator's input closed" in why for _, why in summary["stopped"]), summary["stopped"]
