"""The MJX plant: each run's true robot (rotor inertia included) against MuJoCo C."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from rssm_jax import plant as pl
from rssm_jax.io import to_mjcf
from rssm_jax.robot import Uncertainty, panda, param_box, sample_params


def _c_steps(true, cfg, q0, taus):
    """MuJoCo C on the true robot's own model: Euler steps under the same commands and
    the plant's smoothed friction, constraints off."""
    m = mujoco.MjModel.from_xml_string(to_mjcf(true, timestep=cfg.dt))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    m.dof_damping[:] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    for tau in taus:
        d.ctrl[:] = tau
        d.qfrc_applied[:] = -np.asarray(pl.friction_force(true, cfg, jnp.asarray(d.qvel)))
        mujoco.mj_step(m, d)
    return d.qpos.copy(), d.qvel.copy()


def test_true_armature_enters_the_plant():
    nominal = panda().replace(armature=jnp.full(7, 0.2))
    box = param_box(nominal, Uncertainty(payload_mass=(0.0, 1.0), armature=0.5))
    true = sample_params(jax.random.PRNGKey(0), box)
    assert not np.allclose(true.armature, nominal.armature)  # drawn, not the nominal
    cfg = pl.PlantConfig()
    plant = pl.make_plant(nominal, cfg)
    fields = pl.run_fields(plant, true)
    q0 = jnp.array([0.1, -0.7, 0.2, -2.2, 0.1, 1.6, 0.7])
    taus = np.random.default_rng(0).uniform(-8, 8, (50, 7))
    step = jax.jit(lambda d, tau: pl.step(plant, fields, true, cfg, d, tau))
    d = pl.init_state(plant, q0)
    for tau in taus:
        d = step(d, jnp.asarray(tau))
    q, qd = _c_steps(true, cfg, np.asarray(q0), taus)
    np.testing.assert_allclose(d.qpos, q, atol=1e-10)
    np.testing.assert_allclose(d.qvel, qd, atol=1e-8)
    # The nominal armature instead would move differently: the field is what counts.
    q_nom, _ = _c_steps(true.replace(armature=nominal.armature), cfg, np.asarray(q0), taus)
    assert np.max(np.abs(q_nom - q)) > 1e-6
