"""Small helpers the modules share: static dataclass fields, concreteness, pytree select,
field replacement without validation."""

from __future__ import annotations

import copy
import dataclasses

import jax
import jax.numpy as jnp


def static(**kw):
    """A dataclass field kept out of the pytree's leaves (part of the jit cache key)."""
    return dataclasses.field(metadata=dict(static=True), **kw)


def concrete(*xs) -> bool:
    """Whether no leaf of xs is a tracer, so that Python may read its values."""
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(xs))


def concrete_fields(obj) -> bool:
    """Whether no field of the dataclass ``obj`` holds a tracer (static fields included,
    which a pytree's leaves leave out)."""
    return concrete(*(getattr(obj, f.name) for f in dataclasses.fields(obj)))


def select(c, a, b):
    """The pytree a where c, else b, leaf by leaf (c broadcasts against every leaf)."""
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)


def with_fields(obj, **kw):
    """A copy of the frozen dataclass ``obj`` with fields set, skipping ``__post_init__``:
    the values may be tracers (a batch's per-lane scenario, validated as numbers before)."""
    new = copy.copy(obj)
    for k, v in kw.items():
        object.__setattr__(new, k, v)
    return new
