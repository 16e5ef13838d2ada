"""Test set-up: the CPU, float64, MJX's CPU XLA flags (``docs/design.md`` §9), one host
device, small batches, and XLA's persistent compile cache as the CLI keeps it
(``RSSM_JAX_CACHE``), from the first test on: a rerun compiles only the programs that
changed."""

import os

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import rssm_jax  # noqa: E402
from rssm_jax._xla import HOST_DEVICES  # noqa: E402

# make test's workers already take a core each, which a stream per host device would share,
# so the tests (and the CLI runs they start) use one device unless XLA_FLAGS names a
# count; the multi-device tests set theirs.
if HOST_DEVICES not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {HOST_DEVICES}=1".strip()

rssm_jax.configure_cpu()  # before jax is imported

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
from rssm_jax._xla import use_compile_cache  # noqa: E402

use_compile_cache()

import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", deadline=None, max_examples=60, derandomize=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture
def compiled():
    """The names of the functions XLA compiles while the test runs (listened to only
    for the test's duration)."""
    names = []

    def listener(event, secs, fun_name="", **kw):
        if event == "/jax/core/compile/backend_compile_duration":
            names.append(str(fun_name))

    jax.monitoring.register_event_duration_secs_listener(listener)
    yield names
    jax.monitoring.unregister_event_duration_listener(listener)
