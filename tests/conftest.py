"""Test set-up: the CPU, float64, MJX's CPU XLA flags (``docs/design.md`` §9), small batches."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import rssm_jax  # noqa: E402

rssm_jax.configure_cpu()  # before jax is imported

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
