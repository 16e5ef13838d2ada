"""XLA flags that must be set before jax is imported (DESIGN.md §9).

jaxlib 0.7-0.10 compile CPU code with new fusion emitters that make MJX 100-200× slower
(jax-ml/jax#33761); ``--xla_cpu_use_fusion_emitters=false`` restores it. jaxlib 0.11
no longer knows that flag and aborts on it, so it is added only where it exists.
"""

from __future__ import annotations

import importlib.metadata
import os
import sys

CPU_FLAG = "--xla_cpu_use_fusion_emitters=false"


def _jaxlib_version() -> tuple[int, int]:
    try:
        v = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return (0, 0)
    parts = v.split(".")
    return int(parts[0]), int(parts[1])


def wanted_flags() -> str:
    """The flags this jaxlib takes for MJX on the CPU ('' if none)."""
    return CPU_FLAG if (0, 7) <= _jaxlib_version() < (0, 11) else ""


def apply() -> None:
    """Adds :func:`wanted_flags` to XLA_FLAGS unless jax is already imported or the user
    set the flag; a no-op on GPU-only behaviour."""
    if "jax" in sys.modules:
        return
    flag = wanted_flags()
    current = os.environ.get("XLA_FLAGS", "")
    if flag and "xla_cpu_use_fusion_emitters" not in current:
        os.environ["XLA_FLAGS"] = f"{current} {flag}".strip()
