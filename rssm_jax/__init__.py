"""rssm-jax: robust speed-and-separation monitoring, vectorised in JAX.

The public API (DESIGN.md §2): single-sample, jit- and vmap-compatible functions.
Importing the package before jax adds the CPU XLA flag MJX needs (see ``rssm_jax._xla``).
"""

from rssm_jax import _xla

_xla.apply()

from rssm_jax import (  # noqa: E402
    dynamics,
    geometry,
    human,
    interval,
    plant,
    robot,
    safety,
    simulate,
    supervisor,
)
from rssm_jax.dynamics import ia_rnea, regressor, rnea  # noqa: E402
from rssm_jax.geometry import (  # noqa: E402
    Capsule,
    capsule_distance,
    joint_frames,
    pairwise_distance,
    segment_closest_points,
    tool_point,
)
from rssm_jax.human import HumanConfig, human_capsules  # noqa: E402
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
from rssm_jax.safety import SafetyConfig, clearance, danger, zone_radii, zone_terms  # noqa: E402
from rssm_jax.simulate import RunInputs, RunMetrics, SimConfig  # noqa: E402

__all__ = [
    "Capsule",
    "HumanConfig",
    "Interval",
    "ParamBox",
    "RobotModel",
    "RunInputs",
    "RunMetrics",
    "SafetyConfig",
    "SimConfig",
    "Uncertainty",
    "capsule_distance",
    "clearance",
    "danger",
    "dynamics",
    "from_mjcf",
    "geometry",
    "human",
    "human_capsules",
    "ia_rnea",
    "interval",
    "joint_frames",
    "pairwise_distance",
    "panda",
    "param_box",
    "plant",
    "regressor",
    "rnea",
    "robot",
    "safety",
    "sample_params",
    "segment_closest_points",
    "simulate",
    "supervisor",
    "to_mjcf",
    "tool_point",
    "zone_radii",
    "zone_terms",
]
