"""Torque-limit checks of executed trajectories under sampled robots (paper Sect. 4.2).

The closed-loop metrics themselves (t_s, r_sz,k, T-TIME, R-STOPS, ...) are accumulated in
:mod:`rssm_jax.simulate`; this module re-evaluates an executed motion under other robots.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rssm_jax.dynamics import rnea
from rssm_jax.robot import RobotModel

__all__ = ["max_torque_ratios"]


def max_torque_ratios(robots: RobotModel, q, qd, qdd, tau_max, block: int = 1000):
    """max_t |rnea(robot_k, q(t), q̇(t), q̈(t))| / τ_max per robot and joint: (K, n).

    robots: a RobotModel batched over K; q, qd, qdd: (T, n) the executed motion (rad,
    rad/s, rad/s²); tau_max (n,). Time is processed in blocks of ``block`` steps (padded by
    repeating the last step) to bound memory.
    """
    T = q.shape[0]
    nb = -(-T // block)
    pad = nb * block - T
    q, qd, qdd = (jnp.concatenate([x, jnp.repeat(x[-1:], pad, 0)]) for x in (q, qd, qdd))
    q, qd, qdd = (x.reshape(nb, block, -1) for x in (q, qd, qdd))

    def one_block(carry, x):
        qb, qdb, qddb = x
        tau = jax.vmap(lambda r: jax.vmap(lambda a, b, c: rnea(r, a, b, c))(qb, qdb, qddb))(
            robots
        )  # (K, block, n)
        return jnp.maximum(carry, jnp.max(jnp.abs(tau), axis=1) / tau_max), None

    K = jax.tree.leaves(robots)[0].shape[0]
    init = jnp.zeros((K, q.shape[-1]), q.dtype)
    out, _ = jax.lax.scan(one_block, init, (q, qd, qdd))
    return out
