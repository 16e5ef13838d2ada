"""RobotModel: the Panda of Table A1, MJCF import/export, parameter boxes and sampling."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rssm_jax import Interval
from rssm_jax.io import to_mjcf
from rssm_jax.robot import (
    Uncertainty,
    from_mdh,
    inertial_pi,
    is_physically_consistent,
    panda,
    param_box,
    pi_to_inertial,
    sample_params,
)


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
