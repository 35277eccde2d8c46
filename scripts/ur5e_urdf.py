#!/usr/bin/env python3
"""Writes assets/ur5e/ur5e.urdf from the UR5e's published kinematic and inertial parameters.

    python3 scripts/ur5e_urdf.py > assets/ur5e/ur5e.urdf      (needs numpy)

Where each number comes from is in docs/arm.md. In short:
- the standard Denavit-Hartenberg table (a, d, alpha) and the link masses and centres of mass
  are Universal Robots' own published figures for the UR5e ("DH parameters for calculations of
  kinematics and dynamics");
- joint limits, speeds and torques are the UR5e's technical specification (every joint
  +-360 deg at 180 deg/s; base, shoulder and elbow 150 N m, the wrists 28 N m);
- UR publishes no inertia tensors, so each link's is that of a solid cylinder of the link's
  mass around its segment, the approximation the ROS-Industrial description uses;
- collision shapes are cylinders around each segment (radii from the UR5e's drawings, rounded).

The URDF's link frames are the DH frames: link i's frame is DH frame i-1 turned by joint i about
its z axis, so joint i's fixed origin is link i-1's DH transform Tz(d) Tx(a) Rx(alpha), and the
flange (`tool0`) is DH frame 6. Only primitive shapes are used, so the simulation, the replay
page and the MCAP export draw the arm from this file alone.
"""
import math

import numpy as np

# UR5e, standard DH: (a [m], d [m], alpha [rad]) per joint 1..6.
DH = [
    (0.0, 0.1625, math.pi / 2),
    (-0.425, 0.0, 0.0),
    (-0.3922, 0.0, 0.0),
    (0.0, 0.1333, math.pi / 2),
    (0.0, 0.0997, -math.pi / 2),
    (0.0, 0.0996, 0.0),
]
MASS = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]
# Centres of mass in the DH frame of each link, m.
COM = [
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
]
EFFORT = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
VELOCITY = math.pi  # 180 deg/s, every joint
NAMES = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
# Collision radius of each link's segment, m (the housings: 0.075 at the base and shoulder,
# 0.06 along the upper arm, 0.05 along the forearm, 0.045 at the wrists).
RADIUS = [0.075, 0.06, 0.05, 0.045, 0.045, 0.045]


def dh_fixed(a, d, alpha):
    """Tz(d) Tx(a) Rx(alpha) as a 4x4 matrix."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0, a], [0, c, -s, 0], [0, s, c, d], [0, 0, 0, 1.0]])


def rpy_of(r):
    """URDF roll-pitch-yaw (fixed-axis x, y, z) of a rotation matrix."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:
        return (math.atan2(-r[1, 2], r[1, 1]), pitch, 0.0)
    return (math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0]))


def fmt(v):
    return " ".join(f"{x:.9g}" if abs(x) > 1e-12 else "0" for x in v)


def cylinder_between(p, q, radius):
    """Origin (xyz, rpy) and length of a URDF cylinder (along its z) from point p to point q."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    axis = q - p
    length = float(np.linalg.norm(axis))
    z = axis / length
    x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    r = np.column_stack([x, np.cross(z, x), z])
    return (p + q) / 2, rpy_of(r), length


def inertia_of_cylinder(mass, radius, length, r_axis):
    """Solid cylinder about its centre, axis along the rotation r_axis's z, in the link frame."""
    i_axis = 0.5 * mass * radius**2
    i_perp = mass * (3 * radius**2 + length**2) / 12
    local = np.diag([i_perp, i_perp, i_axis])
    return r_axis @ local @ r_axis.T


def main():
    out = ['<?xml version="1.0"?>', "<!--", __doc__.strip().replace("--", "-"), "-->", '<robot name="ur5e">']
    out += ['  <link name="base_link">', "    <collision>", '      <origin xyz="0 0 0.045" rpy="0 0 0"/>',
            '      <geometry><cylinder radius="0.075" length="0.09"/></geometry>', "    </collision>", "  </link>"]
    for i, ((a, d, alpha), m, com, name, radius) in enumerate(zip(DH, MASS, COM, NAMES, RADIUS)):
        fixed = dh_fixed(a, d, alpha)
        # The segment link i spans in its URDF frame: from the joint to the next joint's origin.
        end = fixed[:3, 3]
        com_urdf = (fixed @ np.array([*com, 1.0]))[:3]
        if np.linalg.norm(end) > 1e-9:
            centre, rpy, length = cylinder_between([0, 0, 0], end, radius)
        else:
            centre, rpy, length = np.zeros(3), (0.0, 0.0, 0.0), 2 * radius
        cr, cp, cy = rpy
        rx = np.array([[1, 0, 0], [0, math.cos(cr), -math.sin(cr)], [0, math.sin(cr), math.cos(cr)]])
        ry = np.array([[math.cos(cp), 0, math.sin(cp)], [0, 1, 0], [-math.sin(cp), 0, math.cos(cp)]])
        rz = np.array([[math.cos(cy), -math.sin(cy), 0], [math.sin(cy), math.cos(cy), 0], [0, 0, 1]])
        inertia = inertia_of_cylinder(m, radius, length, rz @ ry @ rx)
        link = f"{name}_link"
        out += [f'  <link name="{link}">', "    <inertial>", f'      <origin xyz="{fmt(com_urdf)}" rpy="0 0 0"/>',
                f'      <mass value="{m}"/>',
                f'      <inertia ixx="{inertia[0,0]:.6e}" ixy="{inertia[0,1]:.6e}" ixz="{inertia[0,2]:.6e}" '
                f'iyy="{inertia[1,1]:.6e}" iyz="{inertia[1,2]:.6e}" izz="{inertia[2,2]:.6e}"/>',
                "    </inertial>", "    <collision>", f'      <origin xyz="{fmt(centre)}" rpy="{fmt(rpy)}"/>',
                f'      <geometry><cylinder radius="{radius}" length="{length:.6g}"/></geometry>', "    </collision>", "  </link>"]
        parent = "base_link" if i == 0 else f"{NAMES[i - 1]}_link"
        origin = np.eye(4) if i == 0 else dh_fixed(*DH[i - 1])
        out += [f'  <joint name="{name}_joint" type="revolute">', f'    <parent link="{parent}"/>', f'    <child link="{link}"/>',
                f'    <origin xyz="{fmt(origin[:3, 3])}" rpy="{fmt(rpy_of(origin[:3, :3]))}"/>', '    <axis xyz="0 0 1"/>',
                f'    <limit lower="{-2 * math.pi:.9g}" upper="{2 * math.pi:.9g}" effort="{EFFORT[i]}" velocity="{VELOCITY:.9g}"/>',
                "  </joint>"]
    flange = dh_fixed(*DH[5])
    out += ['  <link name="tool0"/>', '  <joint name="flange" type="fixed">', f'    <parent link="{NAMES[5]}_link"/>',
            '    <child link="tool0"/>', f'    <origin xyz="{fmt(flange[:3, 3])}" rpy="{fmt(rpy_of(flange[:3, :3]))}"/>', "  </joint>",
            "</robot>"]
    print("\n".join(out))


if __name__ == "__main__":
    main()
