"""rssm-jax: robust speed-and-separation monitoring, vectorised in JAX.

The public API (DESIGN.md §2): single-sample, jit- and vmap-compatible functions.
"""

from rssm_jax import dynamics, interval, robot
from rssm_jax.dynamics import ia_rnea, regressor, rnea
from rssm_jax.interval import Interval
from rssm_jax.robot import (
    ParamBox,
    RobotModel,
    Uncertainty,
    from_mjcf,
    panda,
    param_box,
    sample_params,
    to_mjcf,
)

__all__ = [
    "Interval",
    "ParamBox",
    "RobotModel",
    "Uncertainty",
    "dynamics",
    "from_mjcf",
    "ia_rnea",
    "interval",
    "panda",
    "param_box",
    "regressor",
    "rnea",
    "robot",
    "sample_params",
    "to_mjcf",
]
