"""The arm's kinematics against an independent library: Pinocchio loads the same URDF."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import liftcell

UR5E = str(Path(__file__).resolve().parents[2] / "assets" / "ur5e" / "ur5e.urdf")


def test_forward_kinematics_agrees_with_pinocchio_at_100_random_configurations():
    arm = liftcell.arm.Arm(UR5E)
    model = pin.buildModelFromUrdf(UR5E)
    data = model.createData()
    tool = model.getFrameId("tool0")
    assert [model.names[i] for i in range(1, model.njoints)] == arm.joint_names
    rng = np.random.default_rng(2019)
    worst_mm, worst_deg = 0.0, 0.0
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 6)
        pin.framesForwardKinematics(model, data, q)
        expected = data.oMf[tool]
        x, y, z, qx, qy, qz, qw = arm.forward(q.tolist())
        ours = pin.SE3(pin.Quaternion(qw, qx, qy, qz).toRotationMatrix(), np.array([x, y, z]))
        worst_mm = max(worst_mm, 1e3 * np.linalg.norm(ours.translation - expected.translation))
        worst_deg = max(worst_deg, np.degrees(np.linalg.norm(pin.log3(ours.rotation.T @ expected.rotation))))
    assert worst_mm < 0.1, f"tool position off by {worst_mm} mm"
    assert worst_deg < 0.01, f"tool orientation off by {worst_deg} deg"


def test_inverse_kinematics_reaches_what_pinocchio_computes():
    arm = liftcell.arm.Arm(UR5E)
    model = pin.buildModelFromUrdf(UR5E)
    data = model.createData()
    tool = model.getFrameId("tool0")
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        pin.framesForwardKinematics(model, data, q)
        target = data.oMf[tool]
        quat = pin.Quaternion(target.rotation)
        pose = (*target.translation.tolist(), quat.x, quat.y, quat.z, quat.w)
        found = arm.inverse(pose, (q + rng.uniform(-0.3, 0.3, 6)).tolist())
        pin.framesForwardKinematics(model, data, np.array(found))
        assert np.linalg.norm(data.oMf[tool].translation - target.translation) < 1e-6


def test_bad_arms_and_angles_are_refused_with_a_reason():
    with pytest.raises(OSError, match="no such file"):
        liftcell.arm.Arm("/nonexistent/arm.urdf")
    with pytest.raises(ValueError, match="no link `gripper`"):
        liftcell.arm.Arm(UR5E, tool_link="gripper")
    arm = liftcell.arm.Arm(UR5E)
    with pytest.raises(ValueError, match="5 angles for an arm of 6 joints"):
        arm.forward([0.0] * 5)
    with pytest.raises(ValueError, match=r"q\[2\] is not finite"):
        arm.forward([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="no configuration"):
        arm.inverse((2.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0), [0.0, -1.5, 1.5, -1.5, -1.5, 0.0])
