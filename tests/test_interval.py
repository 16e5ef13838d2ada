"""Property tests of rssm_jax.interval: the inclusion property against exact references.

For random intervals (moderate, tiny and subnormal, huge, degenerate ``lo == hi``, a few
ulps wide) and random points inside them -- the endpoints, ``lo + t (hi - lo)`` for
rational ``t`` in [0, 1], and for sin/cos the crests inside the interval -- the result
of the operation at the points, computed **exactly**, must lie inside the interval the
module returns. Exact references: :class:`fractions.Fraction` for the rational
operations (float64 endpoints convert to fractions exactly), and for sin/cos a
:mod:`decimal` Taylor series with a 500-digit pi (see :func:`dcos`).

The ops under test are jitted once at module level with fixed shapes, so that hypothesis
loops never re-trace; containment is checked in Python on the returned float64 arrays.
"""

from __future__ import annotations

import math
import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")

from decimal import Decimal, localcontext  # noqa: E402
from fractions import Fraction  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

jax.config.update("jax_enable_x64", True)

from rssm_jax import interval as iv  # noqa: E402
from rssm_jax.interval import Interval  # noqa: E402

try:  # only for a cross-check of the decimal reference; not a dependency of this project
    import mpmath
except ImportError:  # pragma: no cover - depends on the environment
    mpmath = None

F = Fraction
MAX = float(np.finfo(np.float64).max)
TINY = float(np.finfo(np.float64).tiny)  # smallest normal; XLA on CPU flushes below it
SUB = 5e-324  # smallest subnormal
N = 4  # elements per example for the elementwise ops

# -- exact references ------------------------------------------------------------------


def _pi_digits(prec: int) -> Decimal:
    """pi to ``prec`` digits (the series of the :mod:`decimal` documentation)."""
    with localcontext() as ctx:
        ctx.prec = prec + 5
        three = Decimal(3)
        lasts, t, s, n, na, d, da = 0, three, 3, 1, 0, 0, 24
        while s != lasts:
            lasts = s
            n, na = n + na, na + 8
            d, da = d + da, da + 32
            t = (t * n) / d
            s += t
    return s


# 500 digits reduce |x| <= 1.8e308 with ~150 digits to spare.
_PI = _pi_digits(500)
_REF_DIGITS = 45  # significant digits of dcos beyond the integer part of x
_REF_TOL = Decimal("1e-38")  # far below any float64 distinction near cos values


def _dec(x: Fraction) -> Decimal:
    return Decimal(x.numerator) / Decimal(x.denominator)


def _prec_for(x: Fraction) -> int:
    return _REF_DIGITS + len(str(abs(int(x))))


def dcos(x: Fraction, shift: Fraction | None = None) -> Decimal:
    """cos(x - shift * pi) to ~1e-40 absolute, for any float64-sized rational x.

    mpmath is not installed in this environment, so instead of mpmath (or float64 libm,
    which could not tell a one-ulp escape) the reference is a Taylor series in
    :mod:`decimal` after reduction modulo 2 pi with 500 digits of pi, at a precision of
    45 digits beyond the integer digits of x. ``test_decimal_reference`` checks it.
    """
    with localcontext() as ctx:
        ctx.prec = _prec_for(x) + 10
        pi = +_PI
        d = _dec(x) - (_dec(shift) * pi if shift else 0)
        two_pi = 2 * pi
        r = d - (d / two_pi).to_integral_value() * two_pi  # |r| <= pi (+ rounding)
        r2 = r * r
        term, s, i = Decimal(1), Decimal(1), 0
        eps = Decimal(10) ** -(_REF_DIGITS + 8)
        while abs(term) > eps:
            i += 2
            term = -term * r2 / (i * (i - 1))
            s += term
        return s


def dsin(x: Fraction) -> Decimal:
    return dcos(x, F(1, 2))


def _sgn(x: Fraction) -> int:
    return (x > 0) - (x < 0)


# -- containment checks ----------------------------------------------------------------


def _le(a: float, b) -> bool:
    """a <= b for a float64 a (maybe infinite or NaN) and an exact Fraction/Decimal b."""
    if math.isnan(a):
        return False
    if math.isinf(a):
        return a < 0
    return (F(a) if isinstance(b, Fraction) else Decimal(a)) <= b


def _ge(a: float, b) -> bool:
    if math.isnan(a):
        return False
    if math.isinf(a):
        return a > 0
    return (F(a) if isinstance(b, Fraction) else Decimal(a)) >= b


def encloses(lo: float, hi: float, exact) -> bool:
    """Whether the float64 interval [lo, hi] holds the exact number (Fraction or Decimal)."""
    if isinstance(exact, Decimal):  # reference known to _REF_TOL
        return _le(lo, exact + _REF_TOL) and _ge(hi, exact - _REF_TOL)
    return _le(lo, exact) and _ge(hi, exact)


def _fmt(x) -> str:
    if isinstance(x, Fraction):
        try:
            return repr(float(x))
        except OverflowError:  # beyond the float64 range
            return f"{float(x.numerator) if x.numerator < 10**300 else '(big)'}/..."
    return str(x)


def assert_encloses(r: Interval, idx, exact, what: str) -> None:
    lo, hi = float(np.asarray(r.lo)[idx]), float(np.asarray(r.hi)[idx])
    assert encloses(lo, hi, exact), (
        f"{what}: exact value {_fmt(exact)} escapes [{lo!r}, {hi!r}] at {idx}"
    )


# -- strategies ------------------------------------------------------------------------

EDGE = [
    0.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 1.0, 1 + 2**-52, 1 - 2**-53, 3.0, 10.0, 1e-16,
    SUB, 1e-310, TINY, 1.5 * TINY, 3e-308, 2.5e-308, 1e-160, 1e16, 2**53 + 2.0, 1e300,
    MAX, math.pi, math.pi / 2, 2 * math.pi,
]  # fmt: skip
EDGE += [-x for x in EDGE]

MODERATE = st.floats(-1e3, 1e3)
SMALL = st.floats(-1e-290, 1e-290)  # subnormals and normals near the underflow threshold
HUGE = st.floats(1e150, MAX) | st.floats(-MAX, -1e150)
ANY = st.floats(allow_nan=False, allow_infinity=False)  # (hypothesis favours edge values)
REAL = st.one_of(MODERATE, MODERATE, SMALL, HUGE, ANY, st.sampled_from(EDGE))
NONZERO = REAL.filter(lambda x: x != 0.0)

# The points inside the intervals come from a numpy generator seeded by hypothesis (the
# generation of thousands of exact points through hypothesis draws dominated the run time).
SEED = st.integers(0, 2**32 - 1)


def _rand_t(rng, corners: bool = True) -> Fraction:
    """t in [0, 1]: 0 or 1 (if corners), a float, or a rational such as k/3 or k/1001."""
    k = int(rng.integers(0 if corners else 2, 5))
    if k < 2:
        return F(k)
    if k == 2:
        return F(float(rng.random()))
    d = int(rng.choice([3, 7, 10, 1001]))
    return F(int(rng.integers(0, d + 1)), d)


def _step(x: float, n: int) -> float:
    """x moved by n ulps (n < 0 down)."""
    with np.errstate(over="ignore"):
        for _ in range(abs(n)):
            x = float(np.nextafter(x, math.inf if n > 0 else -math.inf))
    return x


_HOW = st.sampled_from(("point", "pair", "ulps", "width"))
_ULPS = st.integers(1, 3)
_WIDTH = st.sampled_from([1e-300, 1e-17, 1e-9, 1e-3, 0.5, 1.0, 7.0, 1e3])


@st.composite
def endpoints(draw):
    """(lo, hi) with lo <= hi: degenerate, two draws, a few ulps wide, or lo + width."""
    a = draw(REAL)
    how = draw(_HOW)
    if how == "point":
        b = a
    elif how == "pair":
        b = draw(REAL)
    elif how == "ulps":
        b = _step(a, draw(_ULPS))
    else:
        b = a + draw(_WIDTH)
    if not math.isfinite(b):
        b = a
    return (a, b) if a <= b else (b, a)


ENDS = endpoints()


def _points(lo: float, hi: float, ts) -> list[Fraction]:
    L, H = F(lo), F(hi)
    return [L + t * (H - L) for t in ts]


def elem_case(ends=ENDS):
    """N intervals and, per element, exact points inside: both endpoints plus 1-2 more."""

    def build(args):
        e, seed = args
        rng = np.random.default_rng(seed)
        lo = [a for a, _ in e]
        hi = [b for _, b in e]
        pts = [_points(a, b, [F(0), F(1), _rand_t(rng, False), _rand_t(rng, False)])
               for a, b in e]  # fmt: skip
        return lo, hi, pts

    return st.tuples(st.lists(ends, min_size=N, max_size=N), SEED).map(build)


ELEMS = elem_case()


def vec_case(shape, npts=6):
    """Intervals of ``shape`` (flattened in the points) and vector points inside them:
    all-lo, all-hi and ``npts`` random mixes of corners and interior points."""
    n = math.prod(shape)

    def build(args):
        e, seed = args
        rng = np.random.default_rng(seed)
        lo = [a for a, _ in e]
        hi = [b for _, b in e]
        vpts = [[F(a) for a in lo], [F(b) for b in hi]]
        for _ in range(npts):
            vpts.append([F(a) + _rand_t(rng) * (F(b) - F(a)) for a, b in e])
        return np.array(lo).reshape(shape), np.array(hi).reshape(shape), vpts

    return st.tuples(st.lists(ENDS, min_size=n, max_size=n), SEED).map(build)


def reals(n):
    return st.lists(REAL, min_size=n, max_size=n)


REALS_N = reals(N)


# Interval.create, jitted: eagerly it costs ~5 ms of dispatches per call. (Traced, it skips
# the lo <= hi check, which test_create_rejects_bad_bounds covers; strategies sort.)
_create = jax.jit(Interval.create)


def mk(lo, hi) -> Interval:
    return _create(np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64))


# -- ops, jitted once with fixed shapes ------------------------------------------------

j_add = jax.jit(lambda a, b: a + b)
j_sub = jax.jit(lambda a, b: a - b)
j_rsub = jax.jit(lambda r, a: r - a)
j_radd = jax.jit(lambda r, a: r + a)
j_neg = jax.jit(lambda a: -a)
j_mul = jax.jit(lambda a, b: a * b)
j_rmul = jax.jit(lambda r, a: r * a)
j_div = jax.jit(lambda a, d: a / d)
j_square = jax.jit(iv.square)
j_sin = jax.jit(iv.sin)
j_cos = jax.jit(iv.cos)
j_sign = jax.jit(iv.sign)
j_abs_max = jax.jit(iv.abs_max)
j_hull = jax.jit(iv.hull)
j_stack = jax.jit(lambda a, r, b: iv.stack([a, r, b]))
j_sum_last = jax.jit(lambda x: iv.isum(x, axis=-1))
j_sum_all = jax.jit(lambda x: iv.isum(x))
j_sum_0 = jax.jit(lambda x: x.sum(axis=0))
j_matvec = jax.jit(iv.matvec)
j_dot = jax.jit(iv.dot)
j_cross = jax.jit(iv.cross)
j_props = jax.jit(lambda a: (a.mid, a.rad, a.width))
j_contains = jax.jit(lambda a, x: a.contains(x))
j_contains_inf = jax.jit(lambda a, x: a.contains(x, atol=np.inf))


def check_unary(r, pts, f, what):
    for i, ps in enumerate(pts):
        for p in ps:
            assert_encloses(r, i, f(p), f"{what}({_fmt(p)})")


def check_binary(r, pa, pb, f, what):
    for i, (ps, qs) in enumerate(zip(pa, pb, strict=True)):
        for p in ps:
            for q in qs:
                assert_encloses(r, i, f(p, q), f"{what}({_fmt(p)}, {_fmt(q)})")


# -- elementwise arithmetic ------------------------------------------------------------


@given(ELEMS, ELEMS)
def test_add_sub_neg_interval(a, b):
    A, B = mk(a[0], a[1]), mk(b[0], b[1])
    check_binary(j_add(A, B), a[2], b[2], lambda p, q: p + q, "add")
    check_binary(j_sub(A, B), a[2], b[2], lambda p, q: p - q, "sub")
    check_unary(j_neg(A), a[2], lambda p: -p, "neg")
    check_binary(A + B, a[2], b[2], lambda p, q: p + q, "eager add")


@given(ELEMS, REALS_N)
def test_add_sub_real(a, r):
    A, R = mk(a[0], a[1]), np.array(r)
    rp = [[F(x)] for x in r]
    check_binary(j_add(A, R), a[2], rp, lambda p, q: p + q, "interval + real")
    check_binary(j_radd(R, A), a[2], rp, lambda p, q: p + q, "real + interval")
    check_binary(j_sub(A, R), a[2], rp, lambda p, q: p - q, "interval - real")
    check_binary(j_rsub(R, A), a[2], rp, lambda p, q: q - p, "real - interval")


@given(ELEMS, ELEMS)
def test_mul_interval(a, b):
    A, B = mk(a[0], a[1]), mk(b[0], b[1])
    check_binary(j_mul(A, B), a[2], b[2], lambda p, q: p * q, "mul")


@given(ELEMS, REALS_N)
def test_mul_real(a, r):
    A, R = mk(a[0], a[1]), np.array(r)
    rp = [[F(x)] for x in r]
    check_binary(j_mul(A, R), a[2], rp, lambda p, q: p * q, "interval * real")
    check_binary(j_rmul(R, A), a[2], rp, lambda p, q: p * q, "real * interval")
    check_binary(j_rmul(jnp.asarray(R), A), a[2], rp, lambda p, q: p * q, "jax * interval")
    check_binary(R * A, a[2], rp, lambda p, q: p * q, "numpy * interval (eager)")
    check_binary(A * 3.0, a[2], [[F(3)]] * N, lambda p, q: p * q, "interval * 3.0")


@given(ELEMS, st.lists(NONZERO, min_size=N, max_size=N))
def test_div_real(a, d):
    A = mk(a[0], a[1])
    dp = [[F(x)] for x in d]
    check_binary(j_div(A, np.array(d)), a[2], dp, lambda p, q: p / q, "interval / real")


def test_div_by_interval_is_refused():
    with pytest.raises(TypeError):
        mk(1.0, 2.0) / mk(1.0, 2.0)


@given(ELEMS)
def test_square(a):
    check_unary(j_square(mk(a[0], a[1])), a[2], lambda p: p * p, "square")


@given(ELEMS)
def test_sign(a):
    check_unary(j_sign(mk(a[0], a[1])), a[2], _sgn, "sign")


@given(ELEMS)
def test_abs_max(a):
    A = mk(a[0], a[1])
    m = np.asarray(j_abs_max(A))
    for i, ps in enumerate(a[2]):
        for p in ps:
            assert _ge(float(m[i]), abs(p)), f"abs_max {m[i]!r} < |{float(p)!r}|"
        # and it is attained: the larger endpoint magnitude of the interval as built
        assert m[i] == max(abs(float(A.lo[i])), abs(float(A.hi[i])))


# -- sin and cos -----------------------------------------------------------------------


def _crests(lo: float, hi: float, offset: Fraction) -> list[Fraction]:
    """Points (offset + j) * pi, j integer, inside [lo, hi]: up to two from each end."""
    x = F(lo)
    with localcontext() as ctx:
        ctx.prec = max(_prec_for(F(lo)), _prec_for(F(hi))) + 10
        pi = +_PI
        j_lo = int(((_dec(F(lo)) / pi) - _dec(offset)).to_integral_value("ROUND_CEILING"))
        j_hi = int(((_dec(F(hi)) / pi) - _dec(offset)).to_integral_value("ROUND_FLOOR"))
        js = sorted({j for j in (j_lo, j_lo + 1, j_hi - 1, j_hi) if j_lo <= j <= j_hi})
        out = []
        for j in js:
            c = F((_dec(offset) + j) * pi)
            if x <= c <= F(hi):
                out.append(c)
    return out


_CREST_W = st.sampled_from([1e-300, 1e-17, 1e-12, 1e-8, 1e-4, 0.5, 3.0, 2 * math.pi,
                            math.nextafter(2 * math.pi, 0), 6.3, 7.0, 100.0])  # fmt: skip


def _near_crest(args):
    """(lo, hi) a few ulps or a given width around m * pi/2: the crests of cos (m even),
    of sin (m odd), for |m| log-uniform in [1, 2**44] (|x| up to ~2.8e13)."""
    e, mant, sign, step, how, ulps, w = args
    m = sign * (mant >> (43 - e))
    with localcontext() as ctx:
        ctx.prec = 80
        c = float(m * _PI / 2)
    lo = _step(c, step)
    return (lo, _step(lo, ulps)) if how else (lo, lo + w)


NEAR_CREST = st.tuples(
    st.integers(0, 43), st.integers(2**43, 2**44 - 1), st.sampled_from([1, -1]),
    st.integers(-3, 2), st.booleans(), st.integers(0, 4), _CREST_W,
).map(_near_crest)  # fmt: skip
TRIG_CASE = elem_case(st.one_of(ENDS, NEAR_CREST, NEAR_CREST))


@settings(max_examples=150)
@given(TRIG_CASE)
def test_cos(a):
    r = j_cos(mk(a[0], a[1]))
    for i, ps in enumerate(a[2]):
        for p in ps + _crests(a[0][i], a[1][i], F(0)):
            assert_encloses(r, i, dcos(p), f"cos({_fmt(p)})")
    assert np.all(np.asarray(r.lo) >= -1.0) and np.all(np.asarray(r.hi) <= 1.0)


@settings(max_examples=150)
@given(TRIG_CASE)
def test_sin(a):
    r = j_sin(mk(a[0], a[1]))
    for i, ps in enumerate(a[2]):
        for p in ps + _crests(a[0][i], a[1][i], F(1, 2)):
            assert_encloses(r, i, dsin(p), f"sin({_fmt(p)})")
    assert np.all(np.asarray(r.lo) >= -1.0) and np.all(np.asarray(r.hi) <= 1.0)


def _bracket(c: Decimal) -> tuple[float, float]:
    """The narrowest float64 interval around the real c."""
    f = float(c)
    return (f if Decimal(f) <= c else _step(f, -1)), (f if Decimal(f) >= c else _step(f, 1))


def test_crests_at_large_arguments():
    """Each crest of cos and sin for |x| from 1 to ~1e15, inside the narrowest float
    interval around it: the bound there must be exactly 1 (maxima) or -1 (minima).
    (Before the fix the minimum test dropped some minima for |x| > ~1e9: the bracket
    [2735253734.7749414, 2735253734.774942] of π + 2πk gave cos >= -0.9999999999999957.)"""
    rng = np.random.default_rng(0)
    js = [int(rng.integers(2**e, 2 ** (e + 1))) * int(rng.choice([-1, 1]))
          for e in range(48) for _ in range(12)]  # fmt: skip
    with localcontext() as ctx:
        ctx.prec = 80
        for f, off, bound in [(iv.cos, 0, 1.0), (iv.cos, 1, -1.0),
                              (iv.sin, F(1, 2), 1.0), (iv.sin, F(-1, 2), -1.0)]:  # fmt: skip
            ends = [_bracket((_dec(F(off)) + 2 * j) * _PI) for j in js]
            r = f(mk([a for a, _ in ends], [b for _, b in ends]))
            got = np.asarray(r.hi if bound > 0 else r.lo)
            bad = [(ends[i], float(got[i])) for i in np.flatnonzero(got != bound)]
            assert not bad, f"{f.__name__} misses {bound} at {len(bad)} crests, e.g. {bad[:3]}"


def test_decimal_reference():
    for x in [0.0, 1e-300, 0.5, 1.0, math.pi / 2, 3.0, 100.0, -7.25, 1e5, 1e10, 1e22, 1e300]:
        assert abs(float(dcos(F(x))) - math.cos(x)) <= 2e-16
        assert abs(float(dsin(F(x))) - math.sin(x)) <= 2e-16
    # cos(1e22) to 20 digits (a classical range-reduction test value)
    assert str(dcos(F(1e22))).startswith("0.52321478539513894549759447338")
    if mpmath is not None:  # pragma: no cover - mpmath is not installed here
        mpmath.mp.dps = 60
        for x in [0.1, 1e10, 1e300]:
            assert abs(dcos(F(x)) - Decimal(str(mpmath.cos(mpmath.mpf(x))))) < Decimal("1e-40")


# -- sums, products of vectors ---------------------------------------------------------


def _check_sum(r, idx, vecs, what):
    for v in vecs:
        assert_encloses(r, idx, sum(v, F(0)), what)


@given(vec_case((6,)))
def test_isum_vector(c):
    lo, hi, vp = c
    _check_sum(j_sum_last(mk(lo, hi)), (), vp, "isum")


@given(vec_case((2, 3)))
def test_isum_axes(c):
    lo, hi, vp = c
    x = mk(lo, hi)
    _check_sum(j_sum_all(x), (), vp, "isum(axis=None)")
    r0 = j_sum_0(x)
    for j in range(3):
        _check_sum(r0, j, [[v[j], v[3 + j]] for v in vp], "sum(axis=0)")


def test_isum_real_and_single_term():
    np.testing.assert_array_equal(iv.isum(jnp.array([1.0, 2.0])), 3.0)
    r = iv.isum(mk([0.1], [0.2]))
    assert float(r.lo) <= 0.1 and float(r.hi) >= 0.2


@given(vec_case((4,)), vec_case((4,)), reals(4))
def test_dot(a, b, w):
    A, B, W = mk(a[0], a[1]), mk(b[0], b[1]), np.array(w)
    for p, q in zip(a[2], b[2], strict=True):
        ex = sum((x * y for x, y in zip(p, q, strict=True)), F(0))
        assert_encloses(j_dot(A, B), (), ex, "dot")
    for p in a[2]:
        ex = sum((x * F(y) for x, y in zip(p, w, strict=True)), F(0))
        assert_encloses(j_dot(A, W), (), ex, "dot(interval, real)")
        assert_encloses(j_dot(W, A), (), ex, "dot(real, interval)")


def _mv(Ap, xp, m, k):
    return [sum((Ap[i * k + j] * xp[j] for j in range(k)), F(0)) for i in range(m)]


@given(reals(12), vec_case((4,)))
def test_matvec_real_matrix(Araw, x):
    A = np.array(Araw).reshape(3, 4)
    X = mk(x[0], x[1])
    r = j_matvec(A, X)
    for xp in x[2]:
        for i, ex in enumerate(_mv([F(v) for v in Araw], xp, 3, 4)):
            assert_encloses(r, i, ex, "matvec(real A, interval x)")


@given(vec_case((3, 4), npts=4), vec_case((4,), npts=4))
def test_matvec_interval_matrix(Ac, x):
    A, X = mk(Ac[0], Ac[1]), mk(x[0], x[1])
    r = j_matvec(A, X)
    for Ap in Ac[2]:
        for xp in x[2][:4]:
            for i, ex in enumerate(_mv(Ap, xp, 3, 4)):
                assert_encloses(r, i, ex, "matvec(interval A, interval x)")
    r2 = j_matvec(A, np.asarray(x[0]))
    for Ap in Ac[2]:
        for i, ex in enumerate(_mv(Ap, [F(v) for v in x[0]], 3, 4)):
            assert_encloses(r2, i, ex, "matvec(interval A, real x)")


def test_matvec_batched_and_real():
    A = jnp.arange(24.0).reshape(2, 3, 4)
    x = jnp.ones((2, 4))
    np.testing.assert_array_equal(iv.matvec(A, x), jnp.einsum("bij,bj->bi", A, x))
    r = iv.matvec(A, mk(np.full((2, 4), 0.9), np.full((2, 4), 1.1)))
    assert r.shape == (2, 3)
    ex = np.asarray(jnp.einsum("bij,bj->bi", A, x))
    assert np.all(np.asarray(r.lo) <= ex) and np.all(ex <= np.asarray(r.hi))


def _cross(p, q):
    return [p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0]]


@given(vec_case((3,)), vec_case((3,)), reals(3))
def test_cross(a, b, w):
    A, B, W = mk(a[0], a[1]), mk(b[0], b[1]), np.array(w)
    wf = [F(v) for v in w]
    r, rl, rr = j_cross(A, B), j_cross(W, A), j_cross(A, W)
    for p, q in zip(a[2], b[2], strict=True):
        for i, ex in enumerate(_cross(p, q)):
            assert_encloses(r, i, ex, "cross")
    for p in a[2]:
        for i, (e1, e2) in enumerate(zip(_cross(wf, p), _cross(p, wf), strict=True)):
            assert_encloses(rl, i, e1, "cross(real, interval)")
            assert_encloses(rr, i, e2, "cross(interval, real)")
    with np.errstate(all="ignore"):
        np.testing.assert_array_equal(iv.cross(W, W), np.cross(W, W))


# -- set operations and views ----------------------------------------------------------


@given(ELEMS, ELEMS, REALS_N)
def test_hull_and_stack(a, b, r):
    A, B, R = mk(a[0], a[1]), mk(b[0], b[1]), np.array(r)
    h = j_hull(A, B)
    np.testing.assert_array_equal(h.lo, np.minimum(A.lo, B.lo))
    np.testing.assert_array_equal(h.hi, np.maximum(A.hi, B.hi))
    check_unary(h, a[2], lambda p: p, "hull(a, b) from a")
    check_unary(h, b[2], lambda p: p, "hull(a, b) from b")
    check_unary(j_hull(A, R), [[F(x)] for x in r], lambda p: p, "hull(a, real)")
    s = j_stack(A, R, B)
    assert s.shape == (3, N)
    for i in range(N):
        for row, ps in ((0, a[2][i]), (1, [F(r[i])]), (2, b[2][i])):
            for p in ps:
                assert_encloses(s, (row, i), p, "stack")
    plain = iv.stack([R, R])
    assert isinstance(plain, jax.Array)
    np.testing.assert_array_equal(plain, np.stack([R, R]))


@given(ELEMS)
def test_mid_rad_width_contains(a):
    lo, hi, pts = a
    A = mk(lo, hi)
    mid, rad, width = (np.asarray(v) for v in j_props(A))
    for i in range(N):
        assert math.isfinite(mid[i]), (lo[i], hi[i], mid[i])  # (rad may round up to inf)
        m, rr = F(float(mid[i])), F(float(rad[i])) if math.isfinite(rad[i]) else None
        # [mid - rad, mid + rad] covers the box, exactly
        assert rr is None or (rr >= 0 and m - rr <= F(lo[i]) and F(hi[i]) <= m + rr), (
            lo[i], hi[i], mid[i], rad[i])  # fmt: skip
        if all(x == 0 or 1e-300 < abs(x) < 1e300 for x in (lo[i], hi[i])):
            assert lo[i] <= mid[i] <= hi[i]
        w = float(A.hi[i]) - float(A.lo[i])  # (Python floats: no FTZ, inf on overflow)
        if w == 0 or TINY <= w < math.inf:  # (a subnormal difference is flushed to 0)
            assert width[i] == w
    lo_, hi_ = np.array(lo), np.array(hi)
    with np.errstate(over="ignore"):
        middle = np.where(np.isfinite(hi_ - lo_), lo_ + (hi_ - lo_) / 2, 0.0)
    for x in (lo_, hi_, middle):
        assert np.all(np.asarray(j_contains(A, x)))
    # (a subnormal x is read as 0 by the comparisons on CPU, so look only at normal ones)
    with np.errstate(over="ignore"):
        below = np.nextafter(np.asarray(A.lo), -np.inf)
    normal = np.isfinite(below) & (np.abs(below) >= TINY)
    assert not np.any(np.asarray(j_contains(A, below)) & normal)
    assert np.all(np.asarray(j_contains_inf(A, below)))


def test_views():
    x = mk(np.zeros((2, 3)), np.ones((2, 3)))
    assert x.shape == (2, 3) and x.ndim == 2 and x.dtype == jnp.float64 and len(x) == 2
    assert x[1].shape == (3,) and x.T.shape == (3, 2) and x.swapaxes(0, 1).shape == (3, 2)
    assert x.reshape(6).shape == (6,) and x.broadcast_to((4, 2, 3)).shape == (4, 2, 3)
    assert +x is x and "Interval(" in repr(x)
    assert iv.point(2.0).lo == 2.0 and iv.as_interval(x) is x


# -- rounding edge cases, explicitly -----------------------------------------------------

# (name, a, b, exact reference on endpoint pairs); a and b are (lo, hi).
BINARY_EDGES = [
    ((0.1, 0.1), (0.2, 0.2)),
    ((1.0, 1.0), (2**-53, 2**-53)),
    ((1e16, 1e16), (1.0, 1.0)),
    ((-0.1, 0.1), (0.2, 0.3)),
    ((1 / 3, 1 / 3), (3.0, 3.0)),
    ((1 + 2**-52, 1 + 2**-52), (1 + 2**-52, 1 + 2**-52)),
    ((3e-308, 3e-308), (-2.5e-308, -2.5e-308)),  # sum in the subnormal range
    ((1e-160, 1e-160), (1e-160, 1e-160)),  # product in the subnormal range
    ((1e-200, 1e-200), (-1e-200, 1e-200)),  # product below the subnormals
    ((1e-310, 1e-310), (1e300, 1e300)),  # subnormal operand times a large one
    ((-SUB, SUB), (1e300, 1e300)),
    ((MAX, MAX), (MAX, MAX)),  # overflow
    ((-MAX, MAX), (-2.0, 3.0)),
    ((0.0, 0.0), (-0.0, 0.0)),
]


@pytest.mark.parametrize("a,b", BINARY_EDGES)
def test_binary_edges(a, b):
    A, B = mk(*a), mk(*b)
    pa, pb = [[F(a[0]), F(a[1])]], [[F(b[0]), F(b[1])]]
    for f, g, name in [
        (lambda x, y: x + y, lambda p, q: p + q, "add"),
        (lambda x, y: x - y, lambda p, q: p - q, "sub"),
        (lambda x, y: x * y, lambda p, q: p * q, "mul"),
        (lambda x, y: iv.hull(x, y), None, "hull"),
    ]:
        r = f(A, B)
        if g is not None:
            check_binary(r.reshape(1), pa, pb, g, name)
    for d in (b[0], b[1]):
        if d != 0:
            check_binary((A / d).reshape(1), pa, [[F(d)]], lambda p, q: p / q, "div")
        check_binary((A * d).reshape(1), pa, [[F(d)]], lambda p, q: p * q, "mul real")
        check_binary((A + d).reshape(1), pa, [[F(d)]], lambda p, q: p + q, "add real")


SUM_EDGES = [
    [0.1, 0.2, 0.3],
    [1.0] + [1e-16] * 7,
    [1e16, 1.0, -1e16],
    [MAX, MAX],
    [MAX, MAX, -MAX],
    [3e-308, -2.5e-308] * 5,  # partial sums in the subnormal range
    [1e-160] * 8,
    [0.1] * 10,
]


@pytest.mark.parametrize("v", SUM_EDGES)
def test_sum_edges(v):
    x = np.array(v)
    ex = sum((F(t) for t in v), F(0))
    assert_encloses(iv.isum(mk(x, x)), (), ex, "isum")
    assert_encloses(iv.dot(mk(x, x), np.ones_like(x)), (), ex, "dot")
    assert_encloses(iv.matvec(x[None, :], mk(np.ones_like(x), np.ones_like(x))), 0, ex,
                    "matvec real")  # fmt: skip
    assert_encloses(iv.matvec(mk(x, x)[None, :], mk(np.ones_like(x), np.ones_like(x))), 0,
                    ex, "matvec interval")  # fmt: skip


_2PI = 2 * math.pi
TRIG_EDGES = [
    (0.0, 0.0),
    (-1e-300, 1e-300),
    (-SUB, SUB),
    (_2PI - 1e-15, _2PI + 1e-15),
    (_2PI, _2PI),
    (math.nextafter(_2PI, 0), math.nextafter(_2PI, 7)),
    (math.pi, math.pi),
    (math.pi - 1e-12, math.pi + 1e-12),
    (2 * math.pi * 1000, 2 * math.pi * 1000),
    (math.pi + 2 * math.pi * 1e6, math.pi + 2 * math.pi * 1e6),
    (math.pi / 2, math.pi / 2),
    (-math.pi / 2 - 1e-9, -math.pi / 2 + 1e-9),
    (0.1, 0.1 + _2PI),  # a full period
    (-100.0, 100.0),
    (1.0, 1.0 + math.nextafter(_2PI, 0)),
    (1e10, 1e10 + 6.0),
    (6.2e15, 6.2e15),
    (1e300, 1e300),
    (-MAX, MAX),
]


@pytest.mark.parametrize("lo,hi", TRIG_EDGES)
def test_trig_edges(lo, hi):
    x = mk(lo, hi).reshape(1)
    rc, rs = iv.cos(x), iv.sin(x)
    pts = _points(lo, hi, [F(0), F(1), F(1, 2), F(1, 3)])
    for p in pts + _crests(lo, hi, F(0)):
        assert_encloses(rc, 0, dcos(p), f"cos({_fmt(p)})")
    for p in pts + _crests(lo, hi, F(1, 2)):
        assert_encloses(rs, 0, dsin(p), f"sin({_fmt(p)})")


SQUARE_EDGES = [
    (-1e-300, 2.0), (-3.0, 2.0), (-2.0, -1e-200), (1e-200, 1e-160), (-SUB, 0.0), (0.0, 0.0),
    (-0.0, 0.0), (1e154, 1e155), (-MAX, -1e300),
]  # fmt: skip


@pytest.mark.parametrize("lo,hi", SQUARE_EDGES)
def test_square_sign_edges(lo, hi):
    x = mk(lo, hi).reshape(1)
    pts = [_points(lo, hi, [F(0), F(1), F(1, 2), F(1, 7)]) + ([F(0)] if lo <= 0 <= hi else [])]
    check_unary(iv.square(x), pts, lambda p: p * p, "square")
    check_unary(iv.sign(x), pts, _sgn, "sign")
    assert float(iv.square(x).lo[0]) >= 0.0


def test_sign_values():
    x = mk([-2.0, -1.0, 0.0, 0.0, 1.0, -0.0], [-1.0, 0.0, 0.0, 1.0, 2.0, 0.0])
    s = iv.sign(x)
    np.testing.assert_array_equal(s.lo, [-1, -1, -1, -1, 1, -1])
    np.testing.assert_array_equal(s.hi, [-1, 1, 1, 1, 1, 1])


# -- construction and the rounding switch ----------------------------------------------


def test_create_rejects_bad_bounds():
    with pytest.raises(ValueError, match="lo > hi"):
        Interval.create(2.0, 1.0)
    with pytest.raises(ValueError, match="lo > hi"):
        Interval.create(np.array([0.0, 3.0]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match="lo > hi"):
        Interval.create(np.nan, 1.0)
    with pytest.raises(ValueError, match="shape"):
        Interval.create(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        Interval.create(0.0, np.zeros(2))
    Interval.create(2.0, 1.0, check=False)  # unchecked: no error
    x = Interval.create(1, 2)
    assert x.dtype == jnp.float64


def test_create_traced_does_not_check():
    f = jax.jit(lambda lo, hi: Interval.create(lo, hi).hi)
    assert float(f(2.0, 1.0)) == 1.0


_ROUND_A = (np.array([0.1, -1.5, 1 / 3, 2.0]), np.array([0.3, 0.7, 0.5, 2.0]))
_ROUND_B = (np.array([0.2, -0.1, 3.0, -1.0]), np.array([0.2, 0.9, 3.5, 1e-3]))


def _all_ops(a, b, A):
    return {
        "add": a + b, "sub": a - b, "mul": a * b, "mulr": a * 0.1, "div": a / 3.0,
        "sum": iv.isum(a), "matvec": iv.matvec(A, a), "dot": iv.dot(a, b),
        "square": iv.square(a), "cos": iv.cos(a), "sin": iv.sin(a),
        "cross": iv.cross(a[:3], b[:3]),
    }  # fmt: skip


def test_outward_rounding_switch():
    a, b = mk(*_ROUND_A), mk(*_ROUND_B)
    A = np.array([[0.1, 0.2, 0.3, 0.4], [-1.0, 2.0, 1 / 3, 7.0]])
    assert iv.rounding_enabled()
    with iv.outward_rounding(False):
        assert not iv.rounding_enabled()
        off = _all_ops(a, b, A)
    assert iv.rounding_enabled()
    on = _all_ops(a, b, A)
    (alo, ahi), (blo, bhi) = _ROUND_A, _ROUND_B
    # without rounding: plain float64 results
    np.testing.assert_array_equal(off["add"].lo, alo + blo)
    np.testing.assert_array_equal(off["add"].hi, ahi + bhi)
    np.testing.assert_array_equal(off["sub"].lo, alo - bhi)
    np.testing.assert_array_equal(off["sub"].hi, ahi - blo)
    prods = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    np.testing.assert_array_equal(off["mul"].lo, prods.min(0))
    np.testing.assert_array_equal(off["mul"].hi, prods.max(0))
    np.testing.assert_array_equal(off["mulr"].lo, alo * 0.1)
    np.testing.assert_array_equal(off["div"].hi, ahi / 3.0)
    np.testing.assert_array_equal(off["sum"].lo, np.float64(alo.sum()))
    np.testing.assert_array_equal(off["square"].hi, np.maximum(alo * alo, ahi * ahi))
    np.testing.assert_array_equal(off["cos"].hi[3], np.cos(2.0))
    # with rounding: at least as wide, and strictly wider where it rounds
    for k in off:
        assert np.all(np.asarray(on[k].lo) <= np.asarray(off[k].lo)), k
        assert np.all(np.asarray(on[k].hi) >= np.asarray(off[k].hi)), k
    with iv.outward_rounding(False):
        rad_off = a.rad
    assert np.all(np.asarray(a.rad) >= np.asarray(rad_off))
    assert np.all(np.asarray(on["add"].lo) < np.asarray(off["add"].lo))
    assert np.all(np.asarray(on["add"].hi) > np.asarray(off["add"].hi))


def test_rounding_switch_is_part_of_the_jit_cache_key():
    a, b = mk(*_ROUND_A), mk(*_ROUND_B)
    f = jax.jit(lambda x, y: x + y)
    with iv.outward_rounding(False):
        plain = f(a, b)
    rounded = f(a, b)  # traced again with rounding on, not the plain trace reused
    np.testing.assert_array_equal(plain.lo, _ROUND_A[0] + _ROUND_B[0])
    assert np.all(np.asarray(rounded.lo) < np.asarray(plain.lo))
    with iv.outward_rounding(False):
        np.testing.assert_array_equal(f(a, b).lo, plain.lo)
    # Set inside a jitted function, it reaches the jitted functions that one calls.
    g = jax.jit(lambda x, y: x + y)

    def unrounded(x, y):
        with iv.outward_rounding(False):
            return g(x, y)

    np.testing.assert_array_equal(jax.jit(unrounded)(a, b).lo, plain.lo)
    np.testing.assert_array_equal(g(a, b).lo, rounded.lo)


# -- jit and vmap ------------------------------------------------------------------------


def _elementwise(a, b, A, r):
    y = iv.square(b) * r + a * b - 2.0 * a
    z = iv.cross(a, b) - iv.sin(a) * iv.cos(b) / 3.0
    s = iv.sign(a - r)
    return iv.stack([y, z, s]), iv.hull(a, -b), iv.abs_max(y), y.mid, y.rad


def _contractions(a, b, A, r):
    """Sums: XLA fuses the products into the reduction under jit, and may then order or
    contract them differently from eager (1-ulp differences)."""
    return (iv.matvec(Interval(A, A + 0.5), a), iv.dot(a, b) + iv.isum(iv.hull(a, b)),
            iv.matvec(A, a), iv.dot(r, a))  # fmt: skip


def _composite_args(seed, batch=()):
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-3, 3, batch + (2, 3))
    w = rng.uniform(0, 1, batch + (2, 3))
    a = mk(lo[..., 0, :], lo[..., 0, :] + w[..., 0, :])
    b = mk(lo[..., 1, :], lo[..., 1, :] + w[..., 1, :])
    return a, b, rng.normal(size=batch + (3, 3)), rng.normal(size=batch + (3,))


def _assert_same(x, y):
    for u, v in zip(jax.tree.leaves(x), jax.tree.leaves(y), strict=True):
        np.testing.assert_array_equal(np.asarray(u), np.asarray(v))


def _assert_close_and_sound(jitted, eager, exact_fn, points):
    """Contractions: jitted and eager agree to a few ulps, and both enclose exact values."""
    np.testing.assert_allclose(jitted.lo, eager.lo, rtol=0, atol=1e-14)
    np.testing.assert_allclose(jitted.hi, eager.hi, rtol=0, atol=1e-14)
    for p in points:
        for i, ex in enumerate(exact_fn(p)):
            assert_encloses(jitted, i, ex, "jitted")
            assert_encloses(eager, i, ex, "eager")


def test_jit_matches_eager():
    for seed in range(3):
        a, b, A, r = args = _composite_args(seed)
        _assert_same(jax.jit(_elementwise)(*args), _elementwise(*args))  # bit for bit
        got, want = jax.jit(_contractions)(*args), _contractions(*args)
        for g, w in zip(got[:2], want[:2], strict=True):
            np.testing.assert_allclose(g.lo, w.lo, rtol=0, atol=1e-14)
            np.testing.assert_allclose(g.hi, w.hi, rtol=0, atol=1e-14)
        pts = [[F(float(v)) for v in a.lo], [F(float(v)) for v in a.hi],
               [F(float(v)) for v in a.mid]]  # fmt: skip
        Af, rf = [[F(float(v)) for v in row] for row in A], [F(float(v)) for v in r]

        def exact_matvec(p, Af=Af):
            return [sum((u * v for u, v in zip(row, p, strict=True)), F(0)) for row in Af]

        def exact_dot(p, rf=rf):
            return [sum((u * v for u, v in zip(rf, p, strict=True)), F(0))]

        _assert_close_and_sound(got[2], want[2], exact_matvec, pts)
        _assert_close_and_sound(got[3].reshape(1), want[3].reshape(1), exact_dot, pts)


def test_vmap_matches_loop():
    B = 5
    args = _composite_args(1, (B,))
    for f, exact in ((_elementwise, True), (_contractions, False)):
        out = jax.jit(jax.vmap(f))(*args)
        for i in range(B):
            one = f(*jax.tree.map(lambda t, i=i: t[i], args))
            got = jax.tree.map(lambda t, i=i: t[i], out)
            if exact:  # elementwise: bit for bit
                _assert_same(got, one)
            else:  # batched contractions may be ordered differently
                for g, o in zip(jax.tree.leaves(got), jax.tree.leaves(one), strict=True):
                    np.testing.assert_allclose(np.asarray(g), np.asarray(o), rtol=0, atol=1e-14)


def test_infinite_endpoints_and_overflow():
    inf = math.inf
    # 0 * inf is 0 as a bound of a product of reals, not NaN
    for a, b in [((1.0, inf), (0.0, 0.0)), ((0.0, 0.0), (-inf, inf)), ((-1.0, 0.0), (0.0, inf))]:
        r = mk(*a) * mk(*b)
        assert not np.isnan(float(r.lo)) and not np.isnan(float(r.hi))
        assert float(r.lo) <= 0.0 <= float(r.hi)
    r = mk(1.0, inf) * 0.0
    assert float(r.lo) <= 0.0 <= float(r.hi)
    # a sum that overflows (in any order of the terms) still encloses the exact sum
    for v in ([MAX, MAX], [MAX, MAX, -MAX], [-MAX, -MAX, MAX, 1.0]):
        x = np.array(v)
        assert_encloses(iv.isum(mk(x, x)), (), sum((F(t) for t in v), F(0)), "isum overflow")
    big = mk([MAX, MAX], [MAX, MAX])
    r = iv.matvec(np.array([[2.0, -2.0]]), big)  # inf - inf inside the real matvec
    assert_encloses(r, 0, F(0), "matvec overflow")


def _near_underflow(rng, n):
    """n floats of both signs from just below the smallest normal (subnormals) to 2**32 times
    it, with some zeros and ones mixed in."""
    x = rng.uniform(0.5, 4.0, n) * TINY * 2.0 ** rng.integers(-3, 30, n)
    x[rng.random(n) < 0.1] = 0.0
    x[rng.random(n) < 0.05] = 1.0
    return x * rng.choice([-1.0, 1.0], n)


def test_near_underflow_threshold():
    """Around tiny the CPU flushes to zero (FTZ/DAZ): 2000 random pairs, every op."""
    rng = np.random.default_rng(7)
    n = 2000
    a0, a1, b0, b1 = (_near_underflow(rng, n) for _ in range(4))
    alo, ahi = np.minimum(a0, a1), np.maximum(a0, a1)
    blo, bhi = np.minimum(b0, b1), np.maximum(b0, b1)
    r = _near_underflow(rng, n)
    A, B = mk(alo, ahi), mk(blo, bhi)
    scale = np.float64(2.0) ** rng.integers(-60, 60, n)
    res = {
        "add": (j_add(A, B), lambda p, q, i: p + q),
        "sub": (j_sub(A, B), lambda p, q, i: p - q),
        "mul": (j_mul(A, B), lambda p, q, i: p * q),
        "mul big": (j_mul(A, scale * 1e250), lambda p, q, i: p * F(scale[i] * 1e250)),
        "add real": (j_add(A, r), lambda p, q, i: p + F(r[i])),
        "mul real": (j_mul(A, r * 1e300), lambda p, q, i: p * F(r[i] * 1e300)),
        "square": (j_square(A), lambda p, q, i: p * p),
    }
    for i in range(n):
        ps = [F(alo[i]), F(ahi[i])]
        qs = [F(blo[i]), F(bhi[i])]
        for name, (out, f) in res.items():
            for p in ps:
                for q in qs:
                    assert_encloses(out, i, f(p, q, i), f"{name}({_fmt(p)}, {_fmt(q)})")
    x = np.stack([alo, blo, -ahi, r], axis=-1)
    s = iv.isum(mk(x, x), axis=-1)
    for i in range(n):
        assert_encloses(s, i, sum((F(v) for v in x[i]), F(0)), "isum near tiny")


def test_division_by_zero_or_subnormal_is_the_whole_line():
    r = mk([1.0, -1.0, 0.0], [2.0, 1.0, 0.0]) / np.array([0.0, SUB, -1e-310])
    np.testing.assert_array_equal(r.lo, -np.inf)
    np.testing.assert_array_equal(r.hi, np.inf)


def test_subnormal_endpoints_are_widened():
    x = mk([SUB, -1e-310, 0.0, -0.0], [1e-310, -SUB, 0.0, 0.0])
    np.testing.assert_array_equal(x.lo, [0.0, -TINY, 0.0, 0.0])
    np.testing.assert_array_equal(x.hi, [TINY, 0.0, 0.0, 0.0])
    p = iv.as_interval(np.array([SUB, -SUB, 1.0]))
    np.testing.assert_array_equal(p.lo, [0.0, -TINY, 1.0])
    np.testing.assert_array_equal(p.hi, [TINY, 0.0, 1.0])
    # results are never subnormal either (the next operation would read them as 0)
    z = mk(0.0, 0.0) + mk(0.0, 0.0)
    assert float(z.hi) >= TINY and float(z.lo) <= -TINY


def test_numpy_left_operands_defer_to_interval():
    x = mk([1.0, 2.0], [2.0, 3.0])
    for r in (np.array([2.0, -1.0]) * x, np.float64(2.0) * x, np.array([1.0, 1.0]) + x,
              np.array([1.0, 1.0]) - x):  # fmt: skip
        assert isinstance(r, Interval)
    r = np.array([1.0, 1.0]) - x
    assert float(r.lo[0]) <= -1.0 <= float(r.hi[0])


def test_interval_is_a_pytree():
    x = mk([0.0, 1.0], [1.0, 2.0])
    leaves, tree = jax.tree.flatten(x)
    assert len(leaves) == 2
    y = jax.tree.unflatten(tree, leaves)
    assert isinstance(y, Interval)
    _assert_same(y, x)
