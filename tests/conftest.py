"""Test set-up: the CPU, float64, MJX's CPU XLA flags (``docs/design.md`` §9), small batches,
and XLA's persistent compile cache as the CLI keeps it (``RSSM_JAX_CACHE``), from the first
test on: a rerun compiles only the programs that changed."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import rssm_jax  # noqa: E402

rssm_jax.configure_cpu()  # before jax is imported

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
from rssm_jax._xla import use_compile_cache  # noqa: E402

use_compile_cache()

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
