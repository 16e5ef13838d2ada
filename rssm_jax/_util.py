"""Small helpers the modules share: static dataclass fields, concreteness, pytree select."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp


def static(**kw):
    """A dataclass field kept out of the pytree's leaves (part of the jit cache key)."""
    return dataclasses.field(metadata=dict(static=True), **kw)


def concrete(*xs) -> bool:
    """Whether no leaf of xs is a tracer, so that Python may read its values."""
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))


def select(c, a, b):
    """The pytree a where c, else b, leaf by leaf (c broadcasts against every leaf)."""
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)
