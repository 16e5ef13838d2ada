"""rssm-jax: robust speed-and-separation monitoring, vectorised in JAX."""

from rssm_jax import interval
from rssm_jax.interval import Interval

__all__ = ["Interval", "interval"]
