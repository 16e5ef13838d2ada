"""Writes ``robots/ur5e.urdf``: a mesh-free Universal Robots UR5e from its published data.

Sources (Universal Robots' support articles "DH parameters for calculations of kinematics
and dynamics" and "Max. joint torques"; the e-Series user manual for speeds and ranges):

* standard DH a, d, α below; masses and centres of mass in the DH frames;
* torque limits 150 N m (base, shoulder, elbow: size-3 joints) and 28 N m (wrists);
* joint speed 180 °/s on every joint; ranges ±360° (elbow ±180° by self-collision).

Universal Robots publishes no inertia tensors, rotor inertias or friction: each link's
inertia here is that of a solid cylinder of the link's mass around its axis (radius and
length below, from the arm's outer dimensions), and armature and friction are zero.
Stop times computed from this model inherit that approximation.

The URDF uses the modified-DH placement (joint i's origin Tx(a_{i-1}) Rx(α_{i-1})
Tz(d_i), the same chain since Tz(d_i) commutes with Rz(θ_i)), each joint origin then
moved along its own axis by ``SHIFT`` (which changes no dynamics) to where the arm's
links are: the shoulder's 0.138 m and the elbow's 0.131 m lateral offsets that DH folds
into d4, so the zones' segments between joint origins follow the upper arm and the
wrist. The link ``flange`` is the tool flange (the DH frame 6) and ``tool0`` a tool
point 0.10 m beyond it.

Run: ``python robots/ur5e.py`` (writes the file next to this script).
"""

from __future__ import annotations

import os

import numpy as np

A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
MASS = [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]
COM_DH = [  # in DH frame i (after joint i's transform), m
    [0.0, -0.02561, 0.00193],
    [0.2125, 0.0, 0.11336],
    [0.15, 0.0, 0.0265],
    [0.0, -0.0018, 0.01634],
    [0.0, 0.0018, 0.01634],
    [0.0, 0.0, -0.001159],
]
# Solid cylinders: (radius, length, axis in DH frame i) of each link.
CYLINDER = [
    (0.075, 0.18, "y"),
    (0.060, 0.425, "x"),
    (0.045, 0.392, "x"),
    (0.045, 0.12, "y"),
    (0.045, 0.12, "y"),
    (0.040, 0.05, "z"),
]
TAU_MAX = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
QD_MAX = [np.pi] * 6
Q_LIM = [2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi]
NAMES = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]
TOOL = 0.10
# Each joint origin's offset along its own axis from the DH placement (m): the upper arm
# 0.138 m out (shoulder offset), the elbow on the upper arm's line, wrist 1 on the
# forearm's (0.138 - 0.131 m), wrists 2 and 3 where their axes meet the previous ones.
SHIFT = [0.0, 0.138, 0.138, 0.007 - D[3], -D[4], -D[5]]


def _rotx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _cylinder(m, r, length, axis):
    side = m * (3 * r * r + length * length) / 12.0
    I = np.full(3, side)
    I["xyz".index(axis)] = 0.5 * m * r * r
    return np.diag(I)


def _fmt(v):
    return " ".join(f"{float(x):.10g}" for x in v)


def urdf() -> str:
    links, joints = ['  <link name="base_link"/>'], []
    parent = "base_link"
    for i in range(6):
        # Link i+1's frame is DH frame i rotated back by Rx(α_i) and shifted by -a_i:
        # DH frame i = link frame · Tx(a_i) Rx(α_i).
        R = _rotx(ALPHA[i])
        c = np.array([A[i], 0.0, -SHIFT[i]]) + R @ np.asarray(COM_DH[i])
        I = R @ _cylinder(MASS[i], *CYLINDER[i]) @ R.T
        name = f"link{i + 1}"
        links.append(
            f'  <link name="{name}">\n'
            f'    <inertial><origin xyz="{_fmt(c)}"/><mass value="{MASS[i]}"/>\n'
            f'      <inertia ixx="{I[0, 0]:.10g}" iyy="{I[1, 1]:.10g}" izz="{I[2, 2]:.10g}" '
            f'ixy="{I[0, 1]:.10g}" ixz="{I[0, 2]:.10g}" iyz="{I[1, 2]:.10g}"/></inertial>\n'
            "  </link>"
        )
        a_prev, al_prev = (A[i - 1], ALPHA[i - 1]) if i else (0.0, 0.0)
        back = SHIFT[i - 1] if i else 0.0  # undo the parent's shift, then make this one
        d = D[i] + SHIFT[i]
        joints.append(
            f'  <joint name="{NAMES[i]}" type="revolute">\n'
            f'    <parent link="{parent}"/><child link="{name}"/>\n'
            f'    <origin xyz="{_fmt([a_prev, -np.sin(al_prev) * d, np.cos(al_prev) * d - back])}" '
            f'rpy="{_fmt([al_prev, 0.0, 0.0])}"/>\n'
            '    <axis xyz="0 0 1"/>\n'
            f'    <limit lower="{-Q_LIM[i]:.10g}" upper="{Q_LIM[i]:.10g}" '
            f'effort="{TAU_MAX[i]:g}" velocity="{QD_MAX[i]:.10g}"/>\n'
            "  </joint>"
        )
        parent = name
    links += ['  <link name="flange"/>', '  <link name="tool0"/>']
    joints.append(
        '  <joint name="flange_joint" type="fixed">\n'
        f'    <parent link="{parent}"/><child link="flange"/>\n'
        f'    <origin xyz="{_fmt([A[5], 0.0, -SHIFT[5]])}" rpy="{_fmt([ALPHA[5], 0.0, 0.0])}"/>\n'
        "  </joint>"
    )
    joints.append(
        '  <joint name="tool_joint" type="fixed">\n'
        '    <parent link="flange"/><child link="tool0"/>\n'
        f'    <origin xyz="0 0 {TOOL:g}"/>\n'
        "  </joint>"
    )
    head = (
        "<?xml version=\"1.0\"?>\n"
        "<!-- Universal Robots UR5e, mesh-free, written by robots/ur5e.py from the published\n"
        "     DH, mass, centre-of-mass, torque and speed data; cylinder inertias (see there). -->\n"
    )
    return head + '<robot name="ur5e">\n' + "\n".join(links + joints) + "\n</robot>\n"


if __name__ == "__main__":
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ur5e.urdf")
    with open(out, "w") as fh:
        fh.write(urdf())
    print(out)
