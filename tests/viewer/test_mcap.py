"""`liftcell export --mcap` read back with independent readers (the `mcap` and
`mcap-ros2-support` packages): every message decodes with its ros2msg schema, and the values
equal the recording's (`ticks.jsonl`, the depth frames). Set LIFTCELL_RECORDING and
LIFTCELL_MCAP (scripts/test.sh does)."""

import json
import os
from collections import Counter
from pathlib import Path

import png
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

RECORDING = Path(os.environ.get("LIFTCELL_RECORDING", ""))
MCAP = Path(os.environ.get("LIFTCELL_MCAP", ""))

# scripts/test.sh makes the recording and its MCAP first: without them the tests fail with
# that reason (never a skip).
@pytest.fixture(autouse=True)
def _the_export_is_there():
    if not MCAP.is_file() or not RECORDING.is_dir():
        pytest.fail("LIFTCELL_MCAP and LIFTCELL_RECORDING name no export: run scripts/test.sh, which makes them")


def ticks():
    with open(RECORDING / "ticks.jsonl") as f:
        return [json.loads(line) for line in f if line.strip()]


def messages():
    with open(MCAP, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            yield schema, channel, message, decoded


@pytest.fixture(scope="module")
def decoded():
    by_topic = {}
    for schema, channel, message, msg in messages():
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
        by_topic.setdefault(channel.topic, []).append((schema.name, message.log_time, msg))
    return by_topic


def test_every_tick_is_on_every_per_tick_topic(decoded):
    n = len(ticks())
    pads = [f"/tactile/m{m}_{'proximal' if m % 2 == 0 else 'distal'}" for m in range(6)]
    for topic in ["/joint_states", "/tf", "/grasp/desired_force", "/grasp/grasp_force", "/grasp/disturbance", "/grasp/phase", *pads]:
        assert len(decoded[topic]) == n, topic
    types = {topic: {s for s, _, _ in msgs} for topic, msgs in decoded.items()}
    assert types["/joint_states"] == {"sensor_msgs/msg/JointState"}
    assert types["/tf"] == {"tf2_msgs/msg/TFMessage"}
    assert types["/camera/depth/image_raw"] == {"sensor_msgs/msg/Image"}
    assert types["/camera/depth/camera_info"] == {"sensor_msgs/msg/CameraInfo"}
    assert types[pads[0]] == {"std_msgs/msg/UInt16MultiArray"}


def test_values_equal_the_recording(decoded):
    recorded = ticks()
    rate = None
    for i, t in enumerate(recorded):
        js = decoded["/joint_states"][i][2]
        assert list(js.position) == t["position_rad"] and list(js.velocity) == t["velocity_rad_s"]
        assert len(js.name) == 7 and all(n.startswith("axis_") for n in js.name)
        stamp = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
        if t["tick"] > 0:
            # The control rate, Hz (a whole number), then every stamp to the nanosecond.
            rate = rate or round(t["tick"] / stamp)
            assert abs(stamp - t["tick"] / rate) <= 1.5e-9
        for m in range(6):
            msg = decoded[f"/tactile/m{m}_{'proximal' if m % 2 == 0 else 'distal'}"][i][2]
            assert list(msg.data) == t["pads"][m]
            rows, cols = msg.layout.dim
            assert (rows.label, cols.label) == ("rows", "cols") and rows.size * cols.size == len(t["pads"][m])
            assert cols.size == 6 and rows.size in (13, 14)
        f = t["forces"]
        assert decoded["/grasp/desired_force"][i][2].data == f["desired_n"]
        assert decoded["/grasp/grasp_force"][i][2].data == f["grasp_n"]
        assert decoded["/grasp/disturbance"][i][2].data == f["disturbance_n"]
        assert decoded["/grasp/phase"][i][2].data == t["phase"]
        tf = decoded["/tf"][i][2].transforms
        # The hand's links, the object, then the arm's frames (with an arm).
        obj = [t["object_pose"]] if t.get("object_pose") else []
        poses = t["links"] + obj + (t["arm"]["links"] if t.get("arm") else [])
        assert len(tf) == len(poses)
        for tr, pose in zip(tf, poses):
            assert tr.header.frame_id == "world"
            p, q = tr.transform.translation, tr.transform.rotation
            assert [p.x, p.y, p.z, q.x, q.y, q.z, q.w] == pytest.approx(pose, abs=1e-6)
        if obj:
            assert tf[len(t["links"])].child_frame_id == "object"


UR5E_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
UR5E_FRAMES = ["base_link", "shoulder_pan_link", "shoulder_lift_link", "elbow_link", "wrist_1_link", "wrist_2_link", "wrist_3_link", "tool0"]


def test_the_arm_has_its_joint_states_and_its_frames_in_tf_and_a_fixed_cell_none(decoded):
    recorded = ticks()
    with_arm = [i for i, t in enumerate(recorded) if t.get("arm")]
    if not with_arm:
        assert "/arm/joint_states" not in decoded, "a fixed-frame cell has no arm topic"
        assert all(tr.child_frame_id not in UR5E_FRAMES for _, _, m in decoded["/tf"] for tr in m.transforms)
        return
    states = decoded["/arm/joint_states"]
    assert len(states) == len(with_arm)
    assert {s for s, _, _ in states} == {"sensor_msgs/msg/JointState"}
    for (_, log_time, js), i in zip(states, with_arm):
        arm = recorded[i]["arm"]
        assert list(js.name) == UR5E_JOINTS
        assert list(js.position) == arm["position_rad"] and list(js.velocity) == arm["velocity_rad_s"]
        assert log_time == decoded["/joint_states"][i][1], "the arm's state is stamped with its tick"
        names = [tr.child_frame_id for tr in decoded["/tf"][i][2].transforms]
        assert names[-len(UR5E_FRAMES):] == UR5E_FRAMES


def test_depth_images_are_the_recorded_frames_in_millimetres(decoded):
    images = decoded["/camera/depth/image_raw"]
    infos = decoded["/camera/depth/camera_info"]
    generations = [t["generation"] for t in ticks() if t.get("intrinsics")]
    assert len(images) == len(infos) == len(generations) > 0
    for (_, _, img), (_, _, info), gen in zip(images, infos, generations):
        assert img.encoding == "16UC1" and img.step == 2 * img.width
        w, h, rows, _ = png.Reader(filename=str(RECORDING / "frames" / f"gen-{gen}.object.png")).read()
        assert (img.width, img.height) == (w, h) == (info.width, info.height)
        raw = bytes(img.data)
        assert len(raw) == 2 * w * h
        expected = b"".join(int(v).to_bytes(2, "little") for row in rows for v in row)
        assert raw == expected
        assert info.k[0] > 0 and info.k[8] == 1.0 and info.distortion_model == "plumb_bob"
