"""XLA flags that must be set before jax is imported (DESIGN.md §9).

jaxlib 0.7-0.10 compile CPU code with new fusion emitters that make MJX 100-200× slower
(jax-ml/jax#33761); ``--xla_cpu_use_fusion_emitters=false`` restores it. jaxlib 0.11
no longer knows that flag and aborts on it, so it is added only where it exists.

``--xla_force_host_platform_device_count`` = the CPU's cores: one XLA:CPU device runs a
batch on about one core, and :func:`~rssm_jax.simulate.simulate` shards its runs over
all devices, so on the CPU this is what uses every core. It also keeps each device's
batch small, and the stop-time solver's loops run as long as their slowest lane: on the
2-core machine 14 Table 1 lanes took 2.1 s per simulated second on 2 devices against
8.0 s on 1 (7 devices: 5.0 s). It changes nothing on a GPU, whose devices are the default.
"""

from __future__ import annotations

import importlib.metadata
import os
import sys

CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"
HOST_DEVICES = "--xla_force_host_platform_device_count"


def _jaxlib_version() -> tuple[int, int]:
    try:
        v = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return (0, 0)
    parts = v.split(".")
    return int(parts[0]), int(parts[1])


def wanted_flags() -> str:
    """The flags this jaxlib takes for MJX on the CPU, and one CPU device per core."""
    flags = [CPU_FLAG] if (0, 7) <= _jaxlib_version() < (0, 11) else []
    flags.append(f"{HOST_DEVICES}={os.cpu_count() or 1}")
    return " ".join(flags)


def apply() -> None:
    """Adds each of :func:`wanted_flags` to XLA_FLAGS unless jax is already imported or
    the user set that flag; a no-op on GPU-only behaviour."""
    if "jax" in sys.modules:
        return
    current = os.environ.get("XLA_FLAGS", "")
    for flag in wanted_flags().split():
        if flag.split("=")[0] not in current:
            current = f"{current} {flag}".strip()
    os.environ["XLA_FLAGS"] = current
