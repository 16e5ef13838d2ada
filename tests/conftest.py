"""Test set-up: float64, the CPU fusion-emitter workaround (DESIGN.md §9), small batches."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

# Before the first jax import: the CPU fusion-emitter flag, where this jaxlib has it.
# isort: off
import rssm_jax  # noqa: E402, F401
import jax  # noqa: E402
# isort: on

jax.config.update("jax_enable_x64", True)

from hypothesis import settings  # noqa: E402

settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
