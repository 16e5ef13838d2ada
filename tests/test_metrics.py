"""Torque re-evaluation of executed motions under sampled robots."""

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax.dynamics import rnea
from rssm_jax.metrics import max_torque_ratios
from rssm_jax.robot import Uncertainty, panda, param_box, sample_params


def test_max_torque_ratios_matches_a_direct_loop():
    robot = panda()
    box = param_box(robot, Uncertainty(payload_mass=(0.0, 1.0)))
    robots = jax.vmap(lambda k: sample_params(k, box))(jax.random.split(jax.random.PRNGKey(0), 5))
    k1, k2, k3 = jax.random.split(jax.random.PRNGKey(1), 3)
    T = 37  # not a multiple of the block: exercises the padding
    q = jax.random.uniform(k1, (T, 7), minval=robot.q_lo, maxval=robot.q_hi)
    qd, qdd = jax.random.normal(k2, (T, 7)), 3.0 * jax.random.normal(k3, (T, 7))
    got = max_torque_ratios(robots, q, qd, qdd, robot.tau_max, block=8)
    ref = np.zeros((5, 7))
    for k in range(5):
        rk = jax.tree.map(lambda x, k=k: x[k], robots)
        tau = jax.vmap(lambda a, b, c, rk=rk: rnea(rk, a, b, c))(q, qd, qdd)
        ref[k] = np.max(np.abs(np.asarray(tau)), axis=0) / np.asarray(robot.tau_max)
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    assert got.shape == (5, 7) and bool(jnp.all(got > 0))
