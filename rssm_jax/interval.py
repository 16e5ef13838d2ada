"""Interval arithmetic over JAX arrays, rounded outward.

An :class:`Interval` holds two arrays of one shape, ``lo <= hi`` elementwise; every
operation returns an interval that contains the exact result of the operation applied to
every pair of points of its operands (the inclusion property of Moore et al. 2009).

Soundness in floating point: each elementary operation (``+``, ``-``, ``*``, ``sin``...)
is computed in the working precision and then widened outward by one ulp with
``jnp.nextafter`` (IEEE operations are correctly rounded, so one ulp covers them), sums of
many terms by the a-priori bound ``gamma_n * sum|x_i|`` of Higham (2002, eq. 3.5), and
``sin``/``cos`` by a few ulps more than libm's error. :func:`outward_rounding` switches
the widening off, for speed studies and derivatives only; it is read when a function is
traced and is part of the jit cache key, so a compiled function always matches it.

Every function here is jit- and vmap-compatible; shapes broadcast as in ``jax.numpy``.
"""

from __future__ import annotations

import contextlib
import dataclasses

import jax
import jax.numpy as jnp

from rssm_jax._util import concrete

__all__ = [
    "Interval",
    "outward_rounding",
    "rounding_enabled",
    "as_interval",
    "point",
    "hull",
    "stack",
    "isum",
    "matvec",
    "dot",
    "cross",
    "square",
    "sin",
    "cos",
    "sign",
    "abs_max",
    "mul",
    "round_down",
    "round_up",
]

# Whether operations widen their results. Its value is part of every jit cache key (a
# jax user context), so a function traced with rounding off is never reused with it on.
_ROUNDING = jax.make_user_context(True)


def outward_rounding(enabled: bool) -> contextlib.AbstractContextManager:
    """Turns outward rounding on or off inside the block; jitted functions called in it
    are traced and compiled for that setting."""
    return _ROUNDING(bool(enabled))


def rounding_enabled() -> bool:
    """Whether outward rounding is on (read where a function is traced)."""
    return bool(_ROUNDING.value)


# XLA's CPU backend flushes subnormal results to zero and reads subnormal operands as zero
# (FTZ and DAZ, comparisons included), so an operation can be off by up to ``tiny`` (the
# smallest normal) absolutely, which one ulp does not cover near zero: _down/_up widen by
# ``tiny`` besides the ulp. Their results are then never subnormal under FTZ/DAZ (a
# subnormal nextafter(x) is read as 0, so 0 becomes -tiny or +tiny; a result in (-tiny,
# tiny) flushes to 0 only where 0 still bounds the exact value), and without FTZ/DAZ
# (GPU float64) subnormals are exact anyway. The constructors widen subnormal endpoints
# given by the caller (_flush_out).
def round_down(x: jax.Array) -> jax.Array:
    """x moved one ulp and ``tiny`` towards −inf (x itself with rounding off)."""
    return jnp.nextafter(x, -jnp.inf) - _tiny(x) if rounding_enabled() else x


def round_up(x: jax.Array) -> jax.Array:
    """x moved one ulp and ``tiny`` towards +inf (x itself with rounding off)."""
    return jnp.nextafter(x, jnp.inf) + _tiny(x) if rounding_enabled() else x


def _flush_out(lo: jax.Array, hi: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Subnormal endpoints widened outward to 0 or +-tiny, which the CPU reads as they are."""
    t = _tiny(lo)

    def subnormal(x):  # by the bits: a comparison with 0 would read a subnormal as 0
        bits = jax.lax.bitcast_convert_type(jnp.abs(x), jnp.dtype(f"int{8 * x.dtype.itemsize}"))
        return (jnp.abs(x) < t) & (bits != 0)

    lo = jnp.where(subnormal(lo), jnp.where(jnp.signbit(lo), -t, 0.0), lo)
    hi = jnp.where(subnormal(hi), jnp.where(jnp.signbit(hi), 0.0, t), hi)
    return lo, hi


def _eps(x: jax.Array) -> jax.Array:
    return jnp.finfo(jnp.result_type(x)).eps


def _tiny(x: jax.Array) -> jax.Array:
    # Covers underflow in products, where a relative error bound does not hold.
    return jnp.finfo(jnp.result_type(x)).tiny


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Interval:
    """A box ``[lo, hi]`` of arrays of equal shape (any shape, any float dtype).

    Build one with :meth:`create` or :func:`as_interval`, which widen subnormal endpoints
    (see :func:`_flush_out`); ``Interval(lo, hi)`` takes the arrays as they are.
    """

    lo: jax.Array
    hi: jax.Array

    # NumPy would otherwise try ``ndarray * Interval`` elementwise, iterating the interval
    # (whose indexing never ends); this makes it defer to Interval.__rmul__ and the like.
    __array_ufunc__ = None

    # -- construction and views ------------------------------------------------
    @staticmethod
    def create(lo, hi, check: bool = True) -> Interval:
        """Builds an interval; ``check`` raises eagerly on ``lo > hi`` or a shape mismatch."""
        lo = jnp.asarray(lo)
        hi = jnp.asarray(hi)
        if lo.shape != hi.shape:
            raise ValueError(f"Interval: lo has shape {lo.shape} but hi has shape {hi.shape}")
        dtype = jnp.result_type(lo, hi, float)
        lo, hi = lo.astype(dtype), hi.astype(dtype)
        if check and concrete(lo, hi):
            bad = ~(lo <= hi)
            if bool(jnp.any(bad)):
                idx = tuple(int(i) for i in jnp.argwhere(bad)[0])
                raise ValueError(
                    f"Interval: lo > hi (or NaN) at index {idx}: "
                    f"lo={float(lo[idx])!r}, hi={float(hi[idx])!r}; need lo <= hi"
                )
        return Interval(*_flush_out(lo, hi))

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def ndim(self) -> int:
        return self.lo.ndim

    @property
    def dtype(self):
        return self.lo.dtype

    @property
    def mid(self) -> jax.Array:
        # Not 0.5 * lo + 0.5 * hi: under jit XLA factors that into (lo + hi) * 0.5, which
        # overflows for huge endpoints of one sign; there hi - lo cannot overflow.
        s = self.lo + self.hi
        return jnp.where(
            jnp.isinf(s) & jnp.isfinite(self.hi - self.lo),
            self.lo + (self.hi - self.lo) * 0.5,
            s * 0.5,
        )

    @property
    def rad(self) -> jax.Array:
        """Radius about :attr:`mid`, rounded up so ``[mid - rad, mid + rad]`` covers the box."""
        m = self.mid
        return round_up(jnp.maximum(self.hi - m, m - self.lo))

    @property
    def width(self) -> jax.Array:
        return self.hi - self.lo

    def contains(self, x, atol: float = 0.0) -> jax.Array:
        """Elementwise ``lo - atol <= x <= hi + atol``."""
        x = jnp.asarray(x)
        return (self.lo - atol <= x) & (x <= self.hi + atol)

    def __getitem__(self, idx) -> Interval:
        return Interval(self.lo[idx], self.hi[idx])

    def __len__(self) -> int:
        return self.lo.shape[0]

    def reshape(self, *shape) -> Interval:
        return Interval(self.lo.reshape(*shape), self.hi.reshape(*shape))

    def broadcast_to(self, shape) -> Interval:
        return Interval(jnp.broadcast_to(self.lo, shape), jnp.broadcast_to(self.hi, shape))

    def swapaxes(self, a: int, b: int) -> Interval:
        return Interval(jnp.swapaxes(self.lo, a, b), jnp.swapaxes(self.hi, a, b))

    @property
    def T(self) -> Interval:
        return Interval(self.lo.T, self.hi.T)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    # -- arithmetic --------------------------------------------------------------
    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __pos__(self) -> Interval:
        return self

    def __add__(self, other) -> Interval:
        if isinstance(other, Interval):
            return Interval(round_down(self.lo + other.lo), round_up(self.hi + other.hi))
        other = jnp.asarray(other)
        return Interval(round_down(self.lo + other), round_up(self.hi + other))

    __radd__ = __add__

    def __sub__(self, other) -> Interval:
        if isinstance(other, Interval):
            return Interval(round_down(self.lo - other.hi), round_up(self.hi - other.lo))
        other = jnp.asarray(other)
        return Interval(round_down(self.lo - other), round_up(self.hi - other))

    def __rsub__(self, other) -> Interval:
        other = jnp.asarray(other)
        return Interval(round_down(other - self.hi), round_up(other - self.lo))

    def __mul__(self, other) -> Interval:
        if isinstance(other, Interval):
            p = jnp.stack(
                [self.lo * other.lo, self.lo * other.hi, self.hi * other.lo, self.hi * other.hi]
            )
            lo, hi = jnp.min(p, axis=0), jnp.max(p, axis=0)
            if rounding_enabled():
                lo, hi = _no_nan(round_down(lo - _tiny(lo)), round_up(hi + _tiny(hi)))
            return Interval(lo, hi)
        other = jnp.asarray(other)
        a, b = self.lo * other, self.hi * other
        lo, hi = jnp.minimum(a, b), jnp.maximum(a, b)
        if rounding_enabled():
            # A subnormal ``other`` is read as 0 on CPU, where the product is |x| * tiny:
            # widen by tiny * (1 + |x|) (t * |x| < tiny flushes to 0, but tiny covers it).
            e = _tiny(lo) * (1 + abs_max(self))
            lo, hi = _no_nan(round_down(lo - e), round_up(hi + e))
        return Interval(lo, hi)

    __rmul__ = __mul__

    def __truediv__(self, other) -> Interval:
        """Division by a real (non-zero) array; interval divisors are not needed here."""
        if isinstance(other, Interval):
            raise TypeError("Interval / Interval is not supported; divide by a real array")
        return _div_real(self, other)

    def sum(self, axis=None) -> Interval:
        return isum(self, axis)


def _no_nan(lo: jax.Array, hi: jax.Array) -> tuple[jax.Array, jax.Array]:
    # An endpoint product 0 * inf (infinite endpoints come from overflow) is NaN in IEEE
    # arithmetic, and so is inf - inf in sums: such a bound is -inf or +inf.
    return jnp.where(jnp.isnan(lo), -jnp.inf, lo), jnp.where(jnp.isnan(hi), jnp.inf, hi)


def _div_real(x: Interval, d) -> Interval:
    d = jnp.asarray(d)
    a, b = x.lo / d, x.hi / d
    lo, hi = jnp.minimum(a, b), jnp.maximum(a, b)
    if rounding_enabled():
        lo, hi = round_down(lo - _tiny(lo)), round_up(hi + _tiny(hi))
        # A zero or subnormal divisor (read as 0 on CPU) gives the whole line, not inf/NaN.
        small = ~(jnp.abs(d) >= _tiny(lo))
        lo, hi = jnp.where(small, -jnp.inf, lo), jnp.where(small, jnp.inf, hi)
    return Interval(lo, hi)


def as_interval(x) -> Interval:
    """An :class:`Interval` as it is, or a real array as the degenerate interval [x, x]."""
    if isinstance(x, Interval):
        return x
    x = jnp.asarray(x, dtype=jnp.result_type(x, float))
    return Interval(*_flush_out(x, x))


def point(x) -> Interval:
    return as_interval(jnp.asarray(x))


def hull(a, b) -> Interval:
    """The smallest interval containing both operands (elementwise)."""
    a, b = as_interval(a), as_interval(b)
    return Interval(jnp.minimum(a.lo, b.lo), jnp.maximum(a.hi, b.hi))


def stack(xs, axis: int = 0):
    """``jnp.stack`` for a list mixing arrays and intervals (an array if none is an interval)."""
    if not any(isinstance(x, Interval) for x in xs):
        return jnp.stack([jnp.asarray(x) for x in xs], axis=axis)
    xs = [as_interval(x) for x in xs]
    shape = jnp.broadcast_shapes(*(x.shape for x in xs))
    xs = [x.broadcast_to(shape) for x in xs]
    return Interval(
        jnp.stack([x.lo for x in xs], axis=axis), jnp.stack([x.hi for x in xs], axis=axis)
    )


def isum(x, axis=None):
    """Sum over ``axis``; for an interval, widened by Higham's bound gamma_{n-1} * sum|x|."""
    if not isinstance(x, Interval):
        return jnp.sum(x, axis=axis)
    lo, hi = jnp.sum(x.lo, axis=axis), jnp.sum(x.hi, axis=axis)
    if rounding_enabled():
        n = x.lo.size if axis is None else _axis_len(x.lo.shape, axis)
        if n > 1:
            u = _eps(lo) / 2
            gamma = (n - 1) * u / (1 - (n - 1) * u)
            err_lo = gamma * jnp.sum(jnp.abs(x.lo), axis=axis)
            err_hi = gamma * jnp.sum(jnp.abs(x.hi), axis=axis)
            # The error terms are themselves rounded: a relative 2u margin covers them; and
            # with underflow each addition may lose up to tiny (flushed to 0 on CPU).
            t = n * _tiny(lo)
            # A sum that overflowed the wrong way (lo to +inf, hi to -inf; NaN from
            # inf - inf) bounds nothing: that side becomes infinite.
            lo = jnp.where(lo < jnp.inf, lo - (err_lo * (1 + 4 * u) + t), -jnp.inf)
            hi = jnp.where(hi > -jnp.inf, hi + (err_hi * (1 + 4 * u) + t), jnp.inf)
        lo, hi = round_down(lo), round_up(hi)
    return Interval(lo, hi)


def _axis_len(shape, axis) -> int:
    axes = (axis,) if isinstance(axis, int) else tuple(axis)
    n = 1
    for a in axes:
        n *= shape[a]
    return n


def mul(a, b):
    """Product that works for any mix of arrays and intervals."""
    if isinstance(a, Interval) or isinstance(b, Interval):
        return a * b if isinstance(a, Interval) else b * a
    return a * b


def matvec(A, x):
    """``A @ x`` over the last axis; ``A`` (..., m, k) and ``x`` (..., k), either interval.

    A real ``A`` with an interval ``x`` uses the centre-radius form
    ``A x_mid ± |A| x_rad``, which is the exact hull for a real matrix.
    """
    if not isinstance(A, Interval) and isinstance(x, Interval):
        A = jnp.asarray(A)
        m, r = x.mid, x.rad
        absA = jnp.abs(A)
        c = _rmatvec(A, m)
        rad = _rmatvec(absA, r)
        if rounding_enabled():
            k = A.shape[-1]
            u = _eps(c) / 2
            gamma = (k + 2) * u / (1 - (k + 2) * u)
            err = gamma * _rmatvec(absA, jnp.abs(m) + r)
            # Underflow: each of the k products and k - 1 additions of c and of rad may
            # lose up to tiny (flushed to 0 on CPU), and a subnormal entry of A reads as 0.
            s = jnp.sum(jnp.abs(m) + r, axis=-1, keepdims=True)
            rad = (rad + err) * (1 + 4 * u) + _tiny(c) * (4 * k + 2 * s)
            # (overflow gives inf - inf = NaN in c or c -+ rad)
            return Interval(*_no_nan(round_down(c - rad), round_up(c + rad)))
        return Interval(c - rad, c + rad)
    if not isinstance(A, Interval) and not isinstance(x, Interval):
        return _rmatvec(A, x)
    return isum(mul(A, _expand(x, -2)), axis=-1)


def _rmatvec(A, x):
    # Broadcast-multiply and sum rather than einsum: XLA's CPU backend runs batched tiny
    # dots (3x3, 3x10) one by one, while the elementwise form fuses.
    return jnp.sum(A * jnp.expand_dims(x, -2), axis=-1)


def _expand(x, axis):
    if isinstance(x, Interval):
        return Interval(jnp.expand_dims(x.lo, axis), jnp.expand_dims(x.hi, axis))
    return jnp.expand_dims(jnp.asarray(x), axis)


def dot(a, b):
    """Inner product over the last axis, for any mix of arrays and intervals.

    A real operand with an interval one takes the centre-radius form of :func:`matvec`.
    """
    if isinstance(b, Interval) and not isinstance(a, Interval):
        return matvec(jnp.expand_dims(jnp.asarray(a), -2), b)[..., 0]
    if isinstance(a, Interval) and not isinstance(b, Interval):
        return matvec(jnp.expand_dims(jnp.asarray(b), -2), a)[..., 0]
    return isum(mul(a, b), axis=-1)


def cross(a, b):
    """Cross product over the last axis (size 3), for any mix of arrays and intervals."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return stack(
        [
            mul(a1, b2) - mul(a2, b1),
            mul(a2, b0) - mul(a0, b2),
            mul(a0, b1) - mul(a1, b0),
        ],
        axis=-1,
    )


def square(x):
    """x² with the dependency handled: [0, max] when the interval holds zero."""
    if not isinstance(x, Interval):
        return x * x
    a, b = x.lo * x.lo, x.hi * x.hi
    hi = jnp.maximum(a, b)
    lo = jnp.where((x.lo <= 0) & (x.hi >= 0), 0.0, jnp.minimum(a, b))
    if rounding_enabled():
        lo, hi = jnp.maximum(round_down(lo - _tiny(lo)), 0.0), round_up(hi + _tiny(hi))
    return Interval(lo, hi)


# libm / XLA sin and cos are within a few ulp; 4 ulp of 1 covers them absolutely.
_TRIG_ULPS = 4.0


def cos(x):
    """cos of an interval: the endpoints' values, 1 or -1 where a crest lies inside."""
    if not isinstance(x, Interval):
        return jnp.cos(x)
    two_pi = 2 * jnp.pi
    ca, cb = jnp.cos(x.lo), jnp.cos(x.hi)
    lo, hi = jnp.minimum(ca, cb), jnp.maximum(ca, cb)
    # A maximum at 2πk or a minimum at π + 2πk inside [lo, hi]; the k test is done with a
    # small slack so that rounding of x / 2π can only add a crest, never drop one. The
    # slack is relative too: lo - π rounds by up to half an ulp of lo, more than the 1e-12
    # once |lo| > ~1e4, and from |lo| ~ 1e9 the minima so dropped (up to an ulp of lo
    # from lo) cost more than the rounding margin below.
    q_max, q_min = x.lo / two_pi, (x.lo - jnp.pi) / two_pi
    k_max = jnp.ceil(q_max - 1e-12 - 1e-15 * jnp.abs(q_max))
    slack = 1e-12 * (1.0 + jnp.abs(x.hi))
    has_max = k_max * two_pi <= x.hi + slack
    k_min = jnp.ceil(q_min - 1e-12 - 1e-15 * jnp.abs(q_min))
    has_min = k_min * two_pi + jnp.pi <= x.hi + slack
    full = (x.hi - x.lo) >= two_pi
    hi = jnp.where(has_max | full, 1.0, hi)
    lo = jnp.where(has_min | full, -1.0, lo)
    if rounding_enabled():
        e = _TRIG_ULPS * _eps(lo)
        lo, hi = jnp.maximum(lo - e, -1.0), jnp.minimum(hi + e, 1.0)
    return Interval(lo, hi)


def sin(x):
    """sin(x) = cos(x - π/2), with the shift rounded outward."""
    if not isinstance(x, Interval):
        return jnp.sin(x)
    return cos(x - jnp.pi / 2)


def sign(x):
    """sign(x); an interval holding 0 gives [-1, 1] (the Coulomb friction set at rest)."""
    if not isinstance(x, Interval):
        return jnp.sign(x)
    lo = jnp.where(x.lo > 0, 1.0, -1.0)
    hi = jnp.where(x.hi < 0, -1.0, 1.0)
    return Interval(lo.astype(x.dtype), hi.astype(x.dtype))


def abs_max(x) -> jax.Array:
    """max(|lo|, |hi|) elementwise: the largest magnitude in the interval."""
    if not isinstance(x, Interval):
        return jnp.abs(x)
    return jnp.maximum(jnp.abs(x.lo), jnp.abs(x.hi))
