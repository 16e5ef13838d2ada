"""Model files in and out: MJCF/URDF import against MuJoCo and Pinocchio, and every refusal."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rssm_jax.dynamics import friction, rnea
from rssm_jax.io import from_mjcf, from_urdf, load_robot, to_mjcf
from rssm_jax.robot import panda

# A 5-joint chain with hinge axes off z, rotated bodies, anchors away from the body
# origins, a jointless body welded to link 3 and a tool site: what from_mjcf must convert.
SKEW_MJCF = """
<mujoco model="skew5">
  <compiler angle="radian" autolimits="true"/>
  <option><flag contact="disable"/></option>
  <worldbody>
    <body name="b1" pos="0.1 0 0.2" quat="0.9 0.1 0.3 0.2">
      <joint name="j1" type="hinge" axis="1 0 0" pos="0.01 0.02 0" range="-2 2"/>
      <inertial pos="0.05 0.01 0.1" mass="2.0" diaginertia="0.03 0.02 0.01"/>
      <body name="b2" pos="0 0.1 0.3" euler="0.3 -0.2 0.5">
        <joint name="j2" type="hinge" axis="0 1 1" range="-2 2"/>
        <inertial pos="0 0.05 0.15" quat="0.7 0.7 0 0" mass="1.5" diaginertia="0.02 0.015 0.01"/>
        <body name="b3" pos="0.2 0 0.1">
          <joint name="j3" type="hinge" axis="0.3 -0.5 0.8" pos="0 0 0.05" range="-2 2"/>
          <inertial pos="0.1 0 0" mass="1.0" fullinertia="0.01 0.012 0.008 0.001 -0.0005 0.0002"/>
          <body name="weld" pos="0.1 0.05 0" euler="0.1 0.2 0.3">
            <inertial pos="0.02 0 0" mass="0.4" diaginertia="0.002 0.001 0.0015"/>
          </body>
          <body name="b4" pos="0.25 0 0" quat="0.5 0.5 0.5 0.5">
            <joint name="j4" type="hinge" axis="0 0 -1" range="-2 2"/>
            <inertial pos="0 0.03 0.02" mass="0.8" diaginertia="0.004 0.003 0.002"/>
            <body name="b5" pos="0 0 0.12" euler="-0.4 0 0.9">
              <joint name="j5" type="hinge" axis="-1 0.2 0" range="-2 2"/>
              <inertial pos="0.01 0.02 0.04" mass="0.5" diaginertia="0.001 0.002 0.0015"/>
              <site name="tip" pos="0 0 0.1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" ctrlrange="-50 50"/> <motor joint="j2" ctrlrange="-40 40"/>
    <motor joint="j3" ctrlrange="-30 30"/> <motor joint="j4" ctrlrange="-20 20"/>
    <motor joint="j5" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
"""
SKEW_QD = [2.0] * 5


def servo_arm(
    base: str = '<freejoint name="float"/>',
    extra: str = "",
    ref: str = "",
    mount: str = 'pos="0.2 -0.1 0.05" quat="0.97 0.1 0 0.2"',
) -> str:
    """A Menagerie-style arm: position servos whose ctrlrange is in radians, torque limits
    in forcerange (one through the joint's actuatorfrcrange instead), armature, damping
    and frictionloss from default classes, a floating base placed off the origin and
    tilted (``mount``), and a two-finger slide gripper coupled by an equality, with an
    attachment site."""
    return f"""
<mujoco model="servo4">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="arm">
      <joint armature="0.1" damping="1.5" frictionloss="0.3" axis="0 0 1" range="-2.9 2.9"/>
      <general dyntype="none" biastype="affine" ctrlrange="-2.9 2.9" forcerange="-80 80"/>
      <default class="wrist">
        <joint armature="0.05" damping="0.4"/>
        <general forcerange="-12 12"/>
      </default>
      <default class="finger"><joint type="slide" axis="0 1 0" range="0 0.04"/></default>
    </default>
  </default>
  <worldbody>
    <body name="base" {mount} childclass="arm">
      {base}
      <inertial pos="0 0 0.05" mass="3" diaginertia="0.02 0.02 0.01"/>
      <body name="l1" pos="0 0 0.3">
        <joint name="a1" {ref}/>
        <inertial pos="0.01 0 -0.05" mass="4" diaginertia="0.05 0.05 0.01"/>
        <body name="l2" quat="1 -1 0 0">
          <joint name="a2" range="-1.7 1.7"/>
          <inertial pos="0 -0.1 0.01" mass="3" fullinertia="0.04 0.01 0.04 0.001 0 0.002"/>
          <body name="l3" pos="0 -0.35 0" quat="1 1 0 0">
            <joint name="a3" class="wrist"/>
            <inertial pos="0.03 0.02 -0.05" mass="2" diaginertia="0.02 0.015 0.01"/>
            <body name="l4" pos="0.08 0 0" quat="1 1 0 0">
              <joint name="a4" class="wrist" actuatorfrcrange="-10 10"/>
              <inertial pos="0 0.05 0.02" mass="1" diaginertia="0.005 0.004 0.003"/>
              <site name="attachment_site" pos="0 0 0.1"/>
              <body name="hand" pos="0 0 0.1">
                <inertial pos="0 0 0.03" mass="0.6" diaginertia="0.002 0.001 0.002"/>
                <body name="finger_l" pos="0 0 0.06">
                  <joint name="f1" class="finger"/>
                  <inertial pos="0 0.01 0.02" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
                </body>
                <body name="finger_r" pos="0 0 0.06" quat="0 0 0 1">
                  <joint name="f2" class="finger"/>
                  <inertial pos="0 0.01 0.02" mass="0.02" diaginertia="1e-5 1e-5 1e-5"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality><joint joint1="f1" joint2="f2"/></equality>
  <actuator>
    <general class="arm" name="s1" joint="a1" gainprm="4500" biasprm="0 -4500 -450"/>
    <general class="arm" name="s2" joint="a2" gainprm="4500" biasprm="0 -4500 -450"
        ctrlrange="-1.7 1.7"/>
    <general class="wrist" name="s3" joint="a3" gainprm="2000" biasprm="0 -2000 -200"/>
    <general class="wrist" name="s4" joint="a4" gainprm="2000" biasprm="0 -2000 -200"
        forcerange="-1000 1000"/>
    <general name="grip" joint="f1" ctrlrange="0 255" gainprm="0.01" biasprm="0 -100 -10"/>
  </actuator>
  {extra}
</mujoco>
"""


ARM = ["a1", "a2", "a3", "a4"]
ARM_QD = [2.0, 2.0, 2.5, 2.5]


def _states(robot, count, seed=0, acc=5.0):
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(robot.q_lo), np.asarray(robot.q_hi)
    q = rng.uniform(lo, hi, (count, robot.n))
    qd = rng.uniform(-1, 1, (count, robot.n)) * np.asarray(robot.qd_max)
    qdd = acc * rng.standard_normal((count, robot.n))
    return q, qd, qdd


_rnea = jax.jit(jax.vmap(rnea, in_axes=(None, 0, 0, 0)))
_fric = jax.jit(jax.vmap(friction, in_axes=(None, 0)))


def _mj_inverse_chain(m, joints, q, qd, qdd):
    """qfrc_inverse at the chain's dofs with every other dof at rest at qpos0 (a free
    base at rest is a fixed one), constraints (and so frictionloss) off."""
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    qa, va = m.jnt_qposadr[jids], m.jnt_dofadr[jids]
    out = np.zeros_like(q)
    for k in range(len(q)):
        d.qpos[:] = m.qpos0
        d.qvel[:] = d.qacc[:] = 0.0
        d.qpos[qa], d.qvel[va], d.qacc[va] = q[k], qd[k], qdd[k]
        mujoco.mj_inverse(m, d)
        out[k] = d.qfrc_inverse[va]
    return out


def _coulomb(robot, qd):
    return np.asarray(robot.fc) * np.sign(qd)


# -- what is read ----------------------------------------------------------------------


def test_servo_arm_limits_armature_friction_and_chain_by_tool_site():
    by_site = from_mjcf(servo_arm(), tool_site="attachment_site", qd_max=ARM_QD)
    by_name = from_mjcf(servo_arm(), joints=ARM, tool_site="attachment_site", qd_max=ARM_QD)
    for r in (by_site, by_name):
        assert r.n == 4 and r.name == "servo4"
        # forcerange, never the servos' ctrlrange (radians); joint a4's actuatorfrcrange
        # is below its actuator's forcerange.
        np.testing.assert_array_equal(r.tau_max, [80, 80, 12, 10])
        np.testing.assert_array_equal(r.armature, [0.1, 0.1, 0.05, 0.05])
        np.testing.assert_array_equal(r.fv, [1.5, 1.5, 0.4, 0.4])
        np.testing.assert_array_equal(r.fc, [0.3] * 4)
        np.testing.assert_array_equal(r.qd_max, ARM_QD)
        np.testing.assert_allclose(r.q_lo, [-2.9, -1.7, -2.9, -2.9])
    # The hand and fingers (frozen at qpos0) are welded into the last link.
    np.testing.assert_allclose(float(by_site.mass[-1]), 1.0 + 0.6 + 0.04)
    np.testing.assert_allclose(np.asarray(by_site.tool_pos), [0, 0, 0.1], atol=1e-12)
    # The base frame is the tilted mount's: the first joint 0.3 m up its z, gravity in it.
    m = mujoco.MjModel.from_xml_string(servo_arm())
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    R = d.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "base")].reshape(3, 3)
    np.testing.assert_allclose(by_site.pos[0], [0, 0, 0.3], atol=1e-12)
    np.testing.assert_allclose(by_site.gravity, R.T @ m.opt.gravity, atol=1e-12)
    assert float(jnp.hypot(*by_site.gravity[:2])) > 1.0  # tilted: not the world's -z


def test_servo_arm_rnea_matches_mj_inverse():
    xml = servo_arm()
    r = from_mjcf(xml, tool_site="attachment_site", qd_max=ARM_QD)
    q, qd, qdd = _states(r, 1000)
    ref = _mj_inverse_chain(mujoco.MjModel.from_xml_string(xml), ARM, q, qd, qdd)
    err = np.max(np.abs(np.asarray(_rnea(r, q, qd, qdd)) - _coulomb(r, qd) - ref))
    assert err <= 1e-9, f"max |rnea - Coulomb - mj_inverse| = {err:.3e} N m"


def test_servo_arm_rnea_matches_pinocchio(tmp_path):
    pin = pytest.importorskip("pinocchio", reason="the [dev] extra installs pin")
    # Pinocchio's MJCF parser takes the fixed-base arm (no floating base, no equality), and
    # places a root body at the origin whatever its pose: the arm stands upright here.
    xml = servo_arm(base="", mount='pos="0 0 0"')
    xml = xml.replace('<equality><joint joint1="f1" joint2="f2"/></equality>', "")
    path = tmp_path / "servo4.xml"
    path.write_text(xml)
    r = from_mjcf(path, tool_site="attachment_site", qd_max=ARM_QD)
    model = pin.buildModelFromMJCF(str(path))
    data = model.createData()
    idx = [model.idx_qs[model.getJointId(j)] for j in ARM]
    q, qd, qdd = _states(r, 1000, seed=1)
    ref = np.zeros_like(q)
    for k in range(len(q)):
        Q, V, A = (np.zeros(model.nq) for _ in range(3))
        Q[idx], V[idx], A[idx] = q[k], qd[k], qdd[k]
        ref[k] = pin.rnea(model, data, Q, V, A)[idx]  # rigid body and armature
    err = np.max(np.abs(np.asarray(_rnea(r, q, qd, qdd) - _fric(r, qd)) - ref))
    assert err <= 1e-9, f"max |rnea - friction - pinocchio| = {err:.3e} N m"


def test_mjcf_round_trip_with_payload_and_armature():
    r = panda(tool_length=0.1).replace(
        payload_mass=jnp.asarray(0.7),
        payload_com=jnp.array([0.01, -0.02, 0.05]),
        payload_inertia=jnp.array([[2e-3, 1e-4, 0], [1e-4, 3e-3, 0], [0, 0, 2.5e-3]]),
        armature=jnp.linspace(0.05, 0.2, 7),
    )
    r2 = from_mjcf(to_mjcf(r))
    assert r2.name == "panda"
    for a, b in zip(jax.tree.leaves(r), jax.tree.leaves(r2), strict=True):
        np.testing.assert_allclose(b, a, atol=1e-12)
    assert from_mjcf(to_mjcf(panda())).armature is None  # zero armature is none


def test_skew_chain_kinematics():
    r = from_mjcf(SKEW_MJCF, tool_site="tip", qd_max=SKEW_QD)
    assert r.n == 5 and r.armature is None
    np.testing.assert_allclose(r.tau_max, [50, 40, 30, 20, 10])  # motors: force = ctrl
    np.testing.assert_allclose(r.mass, [2.0, 1.5, 1.4, 0.8, 0.5])  # weld merged into link 3
    m = mujoco.MjModel.from_xml_string(SKEW_MJCF)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-2, 2, 5)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        # Compose the chain of RobotModel transforms to the tool point.
        R, p = np.eye(3), np.zeros(3)
        for i in range(5):
            c, s = np.cos(q[i]), np.sin(q[i])
            p = p + R @ np.asarray(r.pos[i])
            R = R @ np.asarray(r.rot[i]) @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        p_tool = p + R @ (
            np.asarray(r.flange_pos) + np.asarray(r.flange_rot) @ np.asarray(r.tool_pos)
        )
        np.testing.assert_allclose(p_tool, d.site_xpos[0], atol=1e-12)
        np.testing.assert_allclose(R[:, 2], d.xaxis[4], atol=1e-12)  # joint axis is z


URDF = """<robot name="arm3">
  <link name="base_link">
    <visual><geometry><mesh filename="package://nowhere/base.dae"/></geometry></visual>
  </link>
  <link name="l1"><inertial><origin xyz="0 0.01 0.1"/><mass value="3"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://nowhere/l1.stl"/></geometry></collision>
  </link>
  <link name="l2"><inertial><origin xyz="0.15 0 0.02" rpy="0.1 0 0.2"/><mass value="2"/>
    <inertia ixx="0.003" iyy="0.02" izz="0.02" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.1 0 0"/><mass value="1"/>
    <inertia ixx="0.001" iyy="0.008" izz="0.008" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool0"/>
  <joint name="q1" type="revolute"><parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0.16"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="150" velocity="3.1"/><dynamics damping="2" friction="0.4"/>
  </joint>
  <joint name="q2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.13 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="150" velocity="3.1"/>
  </joint>
  <joint name="q3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.42 0 0"/><axis xyz="0 1 1"/>
    <limit lower="-2.5" upper="2.5" effort="28" velocity="3.2"/>
  </joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool0"/>
    <origin xyz="0.2 0 0"/></joint>
</robot>"""


def test_urdf_arm_against_pinocchio(tmp_path):
    pin = pytest.importorskip("pinocchio", reason="the [dev] extra installs pin")
    path = tmp_path / "arm3.urdf"
    path.write_text(URDF)
    r = load_robot(path, tool_site="tool0")
    np.testing.assert_array_equal(r.tau_max, [150, 150, 28])
    np.testing.assert_array_equal(r.qd_max, [3.1, 3.1, 3.2])
    np.testing.assert_array_equal(r.fv, [2, 0, 0])
    np.testing.assert_array_equal(r.fc, [0.4, 0, 0])
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    q, qd, qdd = _states(r, 1000, seed=2)
    ref = np.stack([pin.rnea(model, data, *x) for x in zip(q, qd, qdd, strict=True)])
    err = np.max(np.abs(np.asarray(_rnea(r, q, qd, qdd) - _fric(r, qd)) - ref))
    assert err <= 1e-9, f"max |rnea - friction - pinocchio| = {err:.3e} N m"
    # The tool frame is the tool0 link: Pinocchio's frame placement at random poses.
    fid = model.getFrameId("tool0")
    from rssm_jax.geometry import tool_point

    for x in q[:5]:
        pin.framesForwardKinematics(model, data, x)
        np.testing.assert_allclose(tool_point(r, x), data.oMf[fid].translation, atol=1e-12)


# -- refusals --------------------------------------------------------------------------


@pytest.mark.parametrize("jtype", ["ball", "free", "slide"])
def test_rejects_other_joints(jtype):
    xml = f"""<mujoco><worldbody><body><joint name="bad" type="{jtype}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match=f"joint 'bad' is a {jtype} joint"):
        from_mjcf(xml, qd_max=[1.0], tau_max=[1.0])


def test_gripper_without_a_chain_choice_is_refused():
    with pytest.raises(ValueError, match="'float' is a free joint.*`joints` or `tool_site`"):
        from_mjcf(servo_arm(), qd_max=ARM_QD)
    with pytest.raises(ValueError, match="'f1' is a slide joint"):
        from_mjcf(servo_arm(), tool_site="finger_l")


def test_rejects_branches_and_joints_left_out(tmp_path):
    xml = """<mujoco><worldbody>
      <body name="a"><joint name="ja" type="hinge"/>
        <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <body name="b"><joint name="jb" type="hinge"/>
          <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
        <body name="c"><joint name="jc" type="hinge"/>
          <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
      </body></worldbody>
      </mujoco>"""
    kw = dict(tau_max=[1.0] * 3, qd_max=[1.0] * 3)
    with pytest.raises(ValueError, match="'jc' does not follow 'jb'"):
        from_mjcf(xml, **kw)
    with pytest.raises(ValueError, match="joint 'a2' moves part of the chain but is not in it"):
        from_mjcf(servo_arm(), joints=["a1", "a3", "a4"], qd_max=ARM_QD[:3])
    with pytest.raises(ValueError, match="no joint named 'a9'.*'a1'"):
        from_mjcf(servo_arm(), joints=["a1", "a9"], qd_max=ARM_QD[:2])
    with pytest.raises(FileNotFoundError, match="no such file"):
        from_mjcf(tmp_path / "missing.xml")


def test_missing_limits_are_errors_naming_the_joints():
    xml = servo_arm().replace('forcerange="-80 80"', "").replace(
        'forcerange="-1000 1000"', ""
    )
    # a1, a2 lose their forcerange; a3 keeps the wrist class's; a4 its actuatorfrcrange.
    with pytest.raises(ValueError, match=r"joints \['a1', 'a2'\] have no torque limit.*tau_max"):
        from_mjcf(xml, tool_site="attachment_site", qd_max=ARM_QD)
    r = from_mjcf(xml, tool_site="attachment_site", qd_max=ARM_QD, tau_max=[50, 50, 12, 10])
    np.testing.assert_array_equal(r.tau_max, [50, 50, 12, 10])
    with pytest.raises(ValueError, match=r"no velocity limit \(MJCF has none\); give qd_max"):
        from_mjcf(servo_arm(), tool_site="attachment_site")
    with pytest.raises(ValueError, match="qd_max has 3 values for the 4 joints"):
        from_mjcf(servo_arm(), tool_site="attachment_site", qd_max=[1.0] * 3)
    with pytest.raises(ValueError, match=r"tau_max: must be > 0 at joints \['a2'\]"):
        from_mjcf(servo_arm(), tool_site="attachment_site", qd_max=ARM_QD,
                  tau_max=[1.0, 0.0, 1.0, 1.0])


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (dict(ref='ref="0.3"'), "'a1' has a non-zero reference"),
        (dict(ref='stiffness="10"'), "'a1' has a spring"),
        (
            dict(extra='<equality><joint joint1="a1" joint2="a3"/></equality>'),
            "equality constraint .* acts on the chain",
        ),
        (
            dict(extra='<tendon><fixed name="t"><joint joint="a2" coef="1"/></fixed></tendon>'),
            "a tendon couples joint 'a2'",
        ),
    ],
)
def test_refuses_what_rnea_cannot_represent(edit, match):
    with pytest.raises(ValueError, match=match):
        from_mjcf(servo_arm(**edit), tool_site="attachment_site", qd_max=ARM_QD)


def test_limits_are_what_the_joint_can_reach_both_ways():
    """A motor's tighter bound wins (force or gain · control), an uneven range gives its
    smaller side."""
    xml = SKEW_MJCF.replace('<motor joint="j1" ctrlrange="-50 50"/>',
                            '<motor joint="j1" ctrlrange="-10 10" forcerange="-100 100"/>')
    xml = xml.replace('<motor joint="j2" ctrlrange="-40 40"/>',
                      '<motor joint="j2" ctrlrange="-40 40" forcerange="-80 30"/>')
    r = from_mjcf(xml, tool_site="tip", qd_max=SKEW_QD)
    np.testing.assert_array_equal(r.tau_max, [10, 30, 30, 20, 10])


def test_payload_flange_and_tool_must_move_with_the_last_link():
    with pytest.raises(ValueError, match="joint 'j4' moves 'tip' but is not in the chain"):
        from_mjcf(SKEW_MJCF, joints=["j1", "j2", "j3"], qd_max=SKEW_QD[:3], tool_site="tip")
    on_b3 = SKEW_MJCF.replace('<body name="weld"', '<site name="tool"/><body name="weld"')
    with pytest.raises(ValueError, match="'tool' must move with the chain's last link"):
        from_mjcf(on_b3, qd_max=SKEW_QD)
    moved = SKEW_MJCF.replace('<body name="weld"', '<body name="payload"')
    with pytest.raises(ValueError, match="'payload' must move with the chain's last link"):
        from_mjcf(moved, tool_site="tip", qd_max=SKEW_QD)
    with pytest.raises(ValueError, match="joint 'a4' moves 'attachment_site' but is not"):
        from_mjcf(servo_arm(), joints=["a1", "a2", "a3"], tool_site="attachment_site",
                  qd_max=ARM_QD[:3])


def test_a_coupling_inside_one_link_is_no_refusal():
    """A gripper's four-bar (a connect between bodies welded into the last link) loads."""
    extra = '<equality><connect body1="hand" body2="finger_l" anchor="0 0 0.06"/></equality>'
    r = from_mjcf(servo_arm(extra=extra), tool_site="attachment_site", qd_max=ARM_QD)
    assert r.n == 4


def test_refuses_gravity_compensation():
    xml = servo_arm().replace('<body name="l2" quat="1 -1 0 0">',
                              '<body name="l2" quat="1 -1 0 0" gravcomp="1">')
    with pytest.raises(ValueError, match="body 'l2' has gravity compensation"):
        from_mjcf(xml, tool_site="attachment_site", qd_max=ARM_QD)


def test_urdf_without_velocity_or_effort(tmp_path):
    bad = URDF.replace(' velocity="3.2"', "").replace(' effort="28"', "")
    with pytest.raises(ValueError, match=r"joints \['q3'\] have no torque limit"):
        from_urdf(bad, tool_site="tool0")
    with pytest.raises(ValueError, match=r"joints \['q3'\] have no velocity limit"):
        from_urdf(bad, tool_site="tool0", tau_max=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="not <robot>"):
        from_urdf("<mujoco/>")
