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


def _zeros_of(f, *args):
    """Zeros shaped as f(*args)'s outputs."""
    return jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), jax.eval_shape(f, *args))


def where_needed(need, f, *args):
    """f(*args) where ``need`` (() bool), zeros of its shapes elsewhere.

    Under ``vmap`` a ``lax.cond`` on a batched predicate runs both branches, so a batch
    would compute f for every lane at every call; here a batch computes f (vmapped, as
    it would have been) when any lane needs it, and nothing otherwise."""

    @jax.custom_batching.custom_vmap
    def g(need, args):
        return jax.lax.cond(need, lambda a: f(*a), lambda a: _zeros_of(f, *a), args)

    @g.def_vmap
    def _batched(axis_size, in_batched, need, args):
        axes = jax.tree.map(lambda b: 0 if b else None, in_batched[1])
        fb = jax.vmap(lambda a: f(*a), in_axes=(axes,))
        out = jax.lax.cond(jnp.any(need), fb, lambda a: _zeros_of(fb, a), args)
        return out, jax.tree.map(lambda _: True, out)

    return g(need, args)
