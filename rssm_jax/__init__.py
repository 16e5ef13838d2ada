"""rssm-jax: robust speed-and-separation monitoring, vectorised in JAX.

The public API (DESIGN.md §2): single-sample, jit- and vmap-compatible functions.
Importing the package before jax adds the CPU XLA flag MJX needs (see ``rssm_jax._xla``).
"""

from rssm_jax import _xla

_xla.apply()

from rssm_jax import dynamics, interval, robot  # noqa: E402
from rssm_jax.dynamics import ia_rnea, regressor, rnea  # noqa: E402
from rssm_jax.interval import Interval  # noqa: E402
from rssm_jax.robot import (  # noqa: E402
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
