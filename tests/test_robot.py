"""RobotModel: the Panda of Table A1, MJCF import/export, parameter boxes and sampling."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rssm_jax import Interval
from rssm_jax.robot import (
    Uncertainty,
    from_mdh,
    from_mjcf,
    inertial_pi,
    is_physically_consistent,
    panda,
    param_box,
    pi_to_inertial,
    sample_params,
    to_mjcf,
)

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


def _fields(r):
    return {
        f: np.asarray(getattr(r, f))
        for f in (
            "rot pos mass com inertia fv fc tau_max qd_max q_lo q_hi flange_rot flange_pos "
            "payload_mass payload_com payload_inertia tool_pos gravity"
        ).split()
    }


def test_panda_matches_table_a1():
    r = panda()
    assert r.n == 7 and r.name == "panda"
    np.testing.assert_allclose(r.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(r.qd_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(np.asarray(r.mass)[[0, 6]], [4.970684, 0.735522])
    np.testing.assert_allclose(r.inertia[3, 0, 1], 2.7716e-2)
    np.testing.assert_allclose(r.inertia[3, 1, 0], 2.7716e-2)
    assert np.all(is_physically_consistent(r.mass, r.inertia))
    # At q = 0 the flange of the MDH chain sits at (a_6, 0, d_1 + d_3 + d_5 - d_F).
    m = mujoco.MjModel.from_xml_string(to_mjcf(r))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "flange")
    np.testing.assert_allclose(
        d.site_xpos[site], [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107], atol=1e-12
    )


def test_mjcf_round_trip_with_payload():
    r = panda(tool_length=0.1).replace(
        payload_mass=jnp.asarray(0.7),
        payload_com=jnp.array([0.01, -0.02, 0.05]),
        payload_inertia=jnp.array([[2e-3, 1e-4, 0], [1e-4, 3e-3, 0], [0, 0, 2.5e-3]]),
    )
    r2 = from_mjcf(to_mjcf(r))
    assert r2.name == "panda"
    for key, v in _fields(r).items():
        np.testing.assert_allclose(_fields(r2)[key], v, atol=1e-12, err_msg=key)


def test_from_mjcf_skew_chain_kinematics():
    r = from_mjcf(SKEW_MJCF, tool_site="tip")
    assert r.n == 5
    np.testing.assert_allclose(r.tau_max, [50, 40, 30, 20, 10])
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
        # The last joint axis is frame z.
        np.testing.assert_allclose(R[:, 2], d.xaxis[4], atol=1e-12)


@pytest.mark.parametrize("jtype", ["ball", "free", "slide"])
def test_from_mjcf_rejects_other_joints(jtype):
    xml = f"""<mujoco><worldbody><body><joint name="bad" type="{jtype}"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match=f"joint 'bad' is a {jtype} joint"):
        from_mjcf(xml)


def test_from_mjcf_rejects_branches_and_missing_files(tmp_path):
    xml = """<mujoco><worldbody>
      <body name="a"><joint type="hinge"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
        <body name="b"><joint type="hinge"/>
          <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
        <body name="c"><joint type="hinge"/>
          <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/></body>
      </body></worldbody>
      </mujoco>"""
    with pytest.raises(ValueError, match="branches the chain"):
        from_mjcf(xml)
    with pytest.raises(FileNotFoundError, match="no such file"):
        from_mjcf(tmp_path / "missing.xml")


def test_from_mdh_validates_inputs():
    r = panda()
    args = dict(
        mdh=np.zeros((7, 4)),
        mass=np.asarray(r.mass),
        com=np.asarray(r.com),
        inertia=np.asarray(r.inertia),
        fv=np.asarray(r.fv),
        fc=np.asarray(r.fc),
        tau_max=np.asarray(r.tau_max),
        qd_max=np.asarray(r.qd_max),
        q_lo=np.asarray(r.q_lo),
        q_hi=np.asarray(r.q_hi),
    )
    bad_mass = np.asarray(r.mass).copy()
    bad_mass[2] = -1.0
    with pytest.raises(ValueError, match="mass: link masses must be >= 0"):
        from_mdh(**{**args, "mass": bad_mass})
    with pytest.raises(ValueError, match=r"com: expected shape \(7, 3\)"):
        from_mdh(**{**args, "com": np.zeros((6, 3))})
    with pytest.raises(ValueError, match="q_lo > q_hi"):
        from_mdh(**{**args, "q_lo": np.asarray(r.q_hi), "q_hi": np.asarray(r.q_lo)})
    bad_I = np.asarray(r.inertia).copy()
    bad_I[1] = np.diag([1.0, 0.1, 0.1])  # violates the triangle inequality
    with pytest.raises(ValueError, match="not physically consistent"):
        from_mdh(**{**args, "inertia": bad_I})


def test_uncertainty_validation():
    with pytest.raises(ValueError, match="payload_mass"):
        Uncertainty(payload_mass=(-0.1, 1.0))
    with pytest.raises(ValueError, match="payload_mass"):
        Uncertainty(payload_mass=(1.0, 0.5))
    with pytest.raises(ValueError, match=r"Uncertainty.mass = -0.05: need a relative bound"):
        Uncertainty(mass=-0.05)
    with pytest.raises(ValueError, match="lo > hi"):
        Interval.create(jnp.array([1.0, 2.0]), jnp.array([1.5, 1.0]))


def test_pi_round_trip_and_box_encloses_image():
    r = panda()
    m, c, I = pi_to_inertial(inertial_pi(r.mass, r.com, r.inertia))
    np.testing.assert_allclose(c, r.com, atol=1e-14)
    np.testing.assert_allclose(I, r.inertia, atol=1e-14)
    box = param_box(r, Uncertainty(payload_mass=(0.0, 1.5)))
    robots = jax.vmap(lambda k: sample_params(k, box))(
        jax.random.split(jax.random.PRNGKey(0), 2000)
    )
    pis = jax.vmap(lambda rb: inertial_pi(rb.mass, rb.com, rb.inertia))(robots)
    assert bool(jnp.all(box.pi.contains(pis)[:, :-1]))  # last link also carries the payload
    assert bool(jnp.all(box.mass.contains(robots.mass)))
    assert bool(jnp.all(box.com.contains(robots.com)))
    assert bool(jnp.all(box.inertia.contains(robots.inertia)))
    assert bool(jnp.all(box.payload_mass.contains(robots.payload_mass)))
    assert bool(jnp.all(is_physically_consistent(robots.mass, robots.inertia)))
    # Samples fill the box: the payload spans most of [0, 1.5] kg.
    assert float(robots.payload_mass.min()) < 0.05 and float(robots.payload_mass.max()) > 1.45
