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
    io,
    plant,
    robot,
    safety,
    simulate,
    stoptime,
    supervisor,
    trajectory,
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
from rssm_jax.io import from_mjcf, from_urdf, load_robot, to_mjcf  # noqa: E402
from rssm_jax.robot import (  # noqa: E402
    ParamBox,
    RobotModel,
    Uncertainty,
    panda,
    param_box,
    sample_params,
)
from rssm_jax.safety import SafetyConfig, clearance, danger, zone_radii, zone_terms  # noqa: E402
from rssm_jax.simulate import RunInputs, RunMetrics, SimConfig  # noqa: E402
from rssm_jax.stoptime import (  # noqa: E402
    StopTimeConfig,
    StopTimeResult,
    stop_margin,
    stop_time,
)
from rssm_jax.trajectory import (  # noqa: E402
    Path,
    TaskConfig,
    TimingState,
    joint_state,
    make_path,
    nominal_timing,
    random_task,
    restart_timing,
    sample_task,
    stop_timing,
)

__all__ = [
    "Capsule",
    "HumanConfig",
    "Interval",
    "ParamBox",
    "Path",
    "RobotModel",
    "RunInputs",
    "RunMetrics",
    "SafetyConfig",
    "SimConfig",
    "StopTimeConfig",
    "StopTimeResult",
    "TaskConfig",
    "TimingState",
    "Uncertainty",
    "capsule_distance",
    "clearance",
    "danger",
    "dynamics",
    "from_mjcf",
    "from_urdf",
    "geometry",
    "human",
    "human_capsules",
    "ia_rnea",
    "interval",
    "joint_frames",
    "io",
    "joint_state",
    "load_robot",
    "make_path",
    "nominal_timing",
    "pairwise_distance",
    "panda",
    "param_box",
    "plant",
    "random_task",
    "regressor",
    "restart_timing",
    "rnea",
    "robot",
    "safety",
    "sample_params",
    "sample_task",
    "segment_closest_points",
    "simulate",
    "stop_margin",
    "stop_time",
    "stop_timing",
    "stoptime",
    "supervisor",
    "to_mjcf",
    "tool_point",
    "trajectory",
    "zone_radii",
    "zone_terms",
]
