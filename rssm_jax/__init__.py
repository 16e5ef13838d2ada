"""rssm-jax: robust speed-and-separation monitoring, vectorised in JAX.

The public API (``docs/design.md`` §2): single-sample, jit- and vmap-compatible functions.
``import rssm_jax`` imports neither jax nor MuJoCo and changes no environment variable:
each name below loads its module on first use. Scripts that run MJX on the CPU call
:func:`configure_cpu` before they import jax.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os

from rssm_jax._xla import configure_cpu as configure_cpu


def _version() -> str:
    try:
        return importlib.metadata.version("rssm-jax")
    except importlib.metadata.PackageNotFoundError:  # a source tree on sys.path
        import tomllib

        path = os.path.join(os.path.dirname(__file__), "..", "pyproject.toml")
        try:
            with open(path, "rb") as fh:
                return tomllib.load(fh)["project"]["version"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "0+unknown"


__version__ = _version()

_SUBMODULES = (
    "dynamics",
    "geometry",
    "human",
    "interval",
    "io",
    "plant",
    "replay",
    "robot",
    "safety",
    "simulate",
    "stoptime",
    "supervisor",
    "trajectory",
)
# module -> the names it exports here
_EXPORTS = {
    "dynamics": ("ia_rnea", "regressor", "rnea"),
    "geometry": (
        "Capsule",
        "capsule_distance",
        "joint_frames",
        "pairwise_distance",
        "segment_closest_points",
        "tool_point",
    ),
    "human": ("HumanConfig", "human_capsules"),
    "interval": ("Interval",),
    "io": ("from_mjcf", "from_urdf", "load_robot", "to_mjcf"),
    "robot": (
        "ParamBox",
        "RobotModel",
        "Uncertainty",
        "build_model",
        "panda",
        "param_box",
        "sample_params",
    ),
    "safety": ("SafetyConfig", "clearance", "danger", "zone_radii", "zone_terms"),
    "simulate": ("RunInputs", "RunMetrics", "SimConfig"),
    "stoptime": ("StopTimeConfig", "StopTimeResult", "stop_margin", "stop_time"),
    "trajectory": (
        "Path",
        "TaskConfig",
        "TimingState",
        "joint_state",
        "make_path",
        "nominal_timing",
        "random_task",
        "restart_timing",
        "sample_task",
        "stop_timing",
    ),
}
_WHERE = {name: mod for mod, names in _EXPORTS.items() for name in names}

__all__ = sorted(
    ["__version__", "configure_cpu", *_SUBMODULES, *_WHERE],
    key=lambda s: (s.startswith("_"), s),
)


def __getattr__(name: str):
    if name in _SUBMODULES:
        return importlib.import_module(f"rssm_jax.{name}")
    if name in _WHERE:
        value = getattr(importlib.import_module(f"rssm_jax.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'rssm_jax' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
