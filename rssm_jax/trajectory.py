"""Paths, timing laws and random tasks (paper Sect. 3.1, ``docs/design.md`` §4).

A task is a joint-space path ``q(γ)``, γ ∈ [0, 1], through ``W + 1`` waypoints (a ready
pose then ``W`` random ones) joined by quintic rest-to-rest segments of equal length in γ,
so ``q'(γ) = q''(γ) = 0`` at every waypoint. Primes are derivatives with respect to γ;
dots are time derivatives. A timing law γ(t) turns the path into a motion (eq. 4):

    q̇ = q'(γ) γ̇,    q̈ = q''(γ) γ̇² + q'(γ) γ̈.

Timing laws here: the nominal one γ = t / t_n, the stop law of eq. 3 (quintic in time,
continuous with the current timing up to γ̈, ending at rest with zero jerk) and the restart
law (a quintic ramp of γ̇ from 0 to 1 / t_n). Outside [0, 1] the path is held: q(γ) is
q(0) below and q(1) above, with q' = q'' = 0 there.

The path and the stop law can also be evaluated over intervals (γ an :class:`Interval`,
or the stop law over a time sub-interval): the results are sound enclosures (every point
value lies inside, floating-point rounding included), used for continuous-time torque
certificates in :mod:`rssm_jax.stoptime`.

Every function is single-sample and jit/vmap-compatible unless it says otherwise. Units:
rad, s; γ is dimensionless, γ̇ in 1/s, γ̈ in 1/s².
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax import interval as iv
from rssm_jax._util import concrete
from rssm_jax._util import static as _static
from rssm_jax.interval import Interval

__all__ = [
    "Path",
    "TimingState",
    "TaskConfig",
    "TaskDraw",
    "PANDA_READY",
    "P1_MAX",
    "make_path",
    "path_eval",
    "joint_state",
    "nominal_timing",
    "stop_coefficients",
    "stop_distance",
    "stop_timing",
    "stop_timing_enclosure",
    "restart_timing",
    "sample_task",
    "task_candidates",
    "random_task",
]

# Franka's "ready" pose (rad); inside the Panda's joint ranges.
PANDA_READY = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)

# Absolute slack (on values of magnitude <= ~10) added to the polynomial enclosures below:
# a few dozen flops on arguments in [0, 1] with coefficient sums <= 60 err by < 1e-13.
_POLY_SLACK = 1e-12


# --------------------------------------------------------------------------------------
# Paths
# --------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Path:
    """A joint-space path through waypoints joined by quintic rest-to-rest segments.

    waypoints: (W + 1, n) rad; row 0 is the start (ready) pose.
    segment_time: () s, the nominal duration of one segment; t_n = W * segment_time.
    Segment k covers γ ∈ [k / W, (k + 1) / W].
    """

    waypoints: jax.Array
    segment_time: jax.Array

    @property
    def n_segments(self) -> int:
        return self.waypoints.shape[-2] - 1

    @property
    def n(self) -> int:
        return self.waypoints.shape[-1]

    @property
    def duration(self) -> jax.Array:
        """Nominal duration t_n (s)."""
        return self.n_segments * self.segment_time


def make_path(waypoints, segment_time=2.0) -> Path:
    """A :class:`Path` from (W + 1, n) waypoints (rad) and a segment duration (s).

    Validates eagerly (shapes, finiteness, segment_time > 0) when the inputs are concrete.
    """
    w = jnp.asarray(waypoints, dtype=jnp.result_type(waypoints, float))
    st = jnp.asarray(segment_time, dtype=w.dtype)
    if w.ndim != 2 or w.shape[0] < 2:
        raise ValueError(f"make_path: waypoints must be (W + 1, n) with W >= 1, got {w.shape}")
    if st.shape != ():
        raise ValueError(f"make_path: segment_time must be a scalar, got shape {st.shape}")
    if concrete(w, st):
        if not bool(jnp.all(jnp.isfinite(w))):
            raise ValueError("make_path: waypoints must be finite")
        if not (bool(jnp.isfinite(st)) and float(st) > 0):
            raise ValueError(f"make_path: segment_time = {float(st)!r} s; need a finite value > 0")
    return Path(w, st)


# Quintic blend p(u) = 10u³ − 15u⁴ + 6u⁵ on u ∈ [0, 1] and its derivatives.
def _p0(u):
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _p1(u):
    v = u * (1.0 - u)
    return 30.0 * v * v


def _p2(u):
    return 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)


# The largest |p'| of the quintic smoothstep p(u) = 10u³ − 15u⁴ + 6u⁵: p'(u) = 30 u² (1 − u)²,
# at u = 1/2 (a path's segments; the human's turns, rssm_jax.human).
P1_MAX = 1.875
_P2_CRIT = (0.5 - np.sqrt(3.0) / 6.0, 0.5 + np.sqrt(3.0) / 6.0)  # roots of p'''


def path_eval(path: Path, gamma):
    """q(γ), q'(γ), q''(γ), each (n,) (rad, rad, rad), for γ a scalar or an Interval.

    A scalar γ is clipped to [0, 1] (the path is held at its ends). An :class:`Interval`
    γ () gives Intervals (n,) enclosing the values over every γ in it: on each segment the
    interval touches, the blend p and its derivatives are bounded exactly through their
    monotone pieces (plus a tiny rounding slack), then combined with the waypoints in
    outward-rounded interval arithmetic, and the hull over the segments is taken.
    """
    if isinstance(gamma, Interval):
        return _path_eval_interval(path, gamma)
    w = path.waypoints
    W = path.n_segments
    g = jnp.clip(jnp.asarray(gamma, dtype=w.dtype), 0.0, 1.0)
    k = jnp.clip(jnp.floor(g * W), 0, W - 1).astype(jnp.int32)
    u = g * W - k
    w0 = w[k]
    d = w[k + 1] - w0
    return w0 + d * _p0(u), d * (_p1(u) * W), d * (_p2(u) * (W * W))


def _range(f, lo, hi, crit):
    """Enclosure of f over [lo, hi] ⊂ [0, 1], f monotone between the critical points."""
    vals = [f(lo), f(hi)]
    inside = []
    for c in crit:
        inside.append((lo <= c) & (c <= hi))
        vals.append(f(jnp.asarray(c, lo.dtype)))
    vmin = jnp.minimum(vals[0], vals[1])
    vmax = jnp.maximum(vals[0], vals[1])
    for ins, v in zip(inside, vals[2:], strict=True):
        vmin = jnp.where(ins, jnp.minimum(vmin, v), vmin)
        vmax = jnp.where(ins, jnp.maximum(vmax, v), vmax)
    return Interval(vmin - _POLY_SLACK, vmax + _POLY_SLACK)


def _path_eval_interval(path: Path, gamma: Interval):
    w = path.waypoints
    W = path.n_segments
    dtype = w.dtype
    # q(γ) = q(clip(γ, 0, 1)), so clipping the interval keeps every value it holds.
    g = Interval(
        jnp.clip(jnp.asarray(gamma.lo, dtype), 0.0, 1.0),
        jnp.clip(jnp.asarray(gamma.hi, dtype), 0.0, 1.0),
    )
    k = jnp.arange(W, dtype=dtype)
    # u = Wγ − k per segment, rounded outward: a γ of segment k has u inside [0, 1] here.
    u = g * W - k  # Interval (W,)
    touched = (u.hi >= 0.0) & (u.lo <= 1.0)
    ul = jnp.clip(u.lo, 0.0, 1.0)
    uh = jnp.clip(u.hi, 0.0, 1.0)
    P0 = Interval(_p0(ul) - _POLY_SLACK, _p0(uh) + _POLY_SLACK)  # p is increasing
    P1 = _range(_p1, ul, uh, (0.5,))
    P2 = _range(_p2, ul, uh, _P2_CRIT)
    wk = iv.as_interval(w[:-1])
    d = iv.as_interval(w[1:]) - wk  # (W, n), outward rounded
    Q0 = wk + d * P0[:, None]
    Q1 = d * (P1[:, None] * float(W))
    Q2 = d * (P2[:, None] * float(W * W))

    def hull_over(Q):
        t = touched[:, None]
        lo = jnp.min(jnp.where(t, Q.lo, jnp.inf), axis=0)
        hi = jnp.max(jnp.where(t, Q.hi, -jnp.inf), axis=0)
        return Interval(lo, hi)

    return hull_over(Q0), hull_over(Q1), hull_over(Q2)


# --------------------------------------------------------------------------------------
# Timing laws
# --------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TimingState:
    """γ (dimensionless), γ̇ (1/s), γ̈ (1/s²); scalars, or Intervals for enclosures."""

    gamma: jax.Array
    gamma_dot: jax.Array
    gamma_ddot: jax.Array


def joint_state(path: Path, timing: TimingState):
    """Joint position, velocity, acceleration (n,) from a timing state (eq. 4).

    q = q(γ), q̇ = q'(γ) γ̇, q̈ = q''(γ) γ̇² + q'(γ) γ̈. If any field of ``timing`` is an
    :class:`Interval`, the three results are Intervals enclosing every combination.
    """
    g, gd, gdd = timing.gamma, timing.gamma_dot, timing.gamma_ddot
    if any(isinstance(x, Interval) for x in (g, gd, gdd)):
        g, gd, gdd = iv.as_interval(g), iv.as_interval(gd), iv.as_interval(gdd)
        q, dq, ddq = path_eval(path, g)
        return q, dq * gd, ddq * iv.square(gd) + dq * gdd
    q, dq, ddq = path_eval(path, g)
    return q, dq * gd, ddq * gd * gd + dq * gdd


def nominal_timing(t, t_n) -> TimingState:
    """The nominal law γ = t / t_n (s, s): γ̇ = 1 / t_n on [0, t_n], held (γ̇ = 0) outside."""
    t = jnp.asarray(t, dtype=jnp.result_type(t, float))
    t_n = jnp.asarray(t_n, dtype=t.dtype)
    moving = (t >= 0.0) & (t <= t_n)
    return TimingState(
        gamma=jnp.clip(t / t_n, 0.0, 1.0),
        gamma_dot=jnp.where(moving, 1.0 / t_n, 0.0),
        gamma_ddot=jnp.zeros_like(t),
    )


def stop_coefficients(v0, a0, T):
    """c3, c4, c5 of the stop law (``docs/design.md`` §4) for γ̇* = v0, γ̈* = a0, stop time T (s)."""
    c3 = -(a0 * T + 2.0 * v0) / T**2
    c4 = (3.0 * a0 * T + 8.0 * v0) / (4.0 * T**3)
    c5 = -(a0 * T + 3.0 * v0) / (5.0 * T**4)
    return c3, c4, c5


def stop_distance(state0: TimingState, T):
    """Δγ = T (a0 T + 8 v0) / 20 covered by the stop law of duration T (s)."""
    return T * (state0.gamma_ddot * T + 8.0 * state0.gamma_dot) / 20.0


def stop_timing(state0: TimingState, T, tau) -> TimingState:
    """The stop law of eq. 3 at time ``tau`` (s) after t*, for stop time ``T`` (s).

    γ_s(τ) = γ* + v0 τ + a0 τ²/2 + c3 τ³ + c4 τ⁴ + c5 τ⁵ matches (γ*, v0, a0) at τ = 0 and
    ends at τ = T with γ̇ = γ̈ = 0 and zero jerk; beyond T the stop is held, before 0
    clamped to the start. γ̇ and γ̈ use the factored forms
    γ̇ = (1 − s)³ (v0 (1 + 3s) + a0 T s),  γ̈ = (1 − s)² (a0 (1 − 4s) − 12 v0 s / T),
    s = τ / T, which equal the polynomial's derivatives and keep the sign of γ̇ exact
    (no reversal iff v0 >= 0 and 4 v0 + a0 T >= 0).
    """
    g0, v0, a0 = state0.gamma, state0.gamma_dot, state0.gamma_ddot
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    tau = jnp.clip(jnp.asarray(tau, dtype=T.dtype), 0.0, T)
    c3, c4, c5 = stop_coefficients(v0, a0, T)
    gamma = g0 + tau * (v0 + tau * (0.5 * a0 + tau * (c3 + tau * (c4 + tau * c5))))
    s = tau / T
    r = 1.0 - s
    gd = r * r * r * (v0 * (1.0 + 3.0 * s) + a0 * T * s)
    gdd = r * r * (a0 * (1.0 - 4.0 * s) - 12.0 * v0 * s / T)
    return TimingState(gamma, gd, gdd)


# Shape functions of the stop law in s = τ / T on [0, 1] (see stop_timing):
#   γ  = γ* + T (v0 A(s) + a0 T B(s)),  γ̇ = v0 C(s) + a0 T D(s),  γ̈ = a0 E(s) − 12 v0/T F(s)
def _A(s):  # ∫C: s − 2s³ + 2s⁴ − 3s⁵/5, increasing (A' = C >= 0)
    return s * (1.0 + s * s * (-2.0 + s * (2.0 - 0.6 * s)))


def _B(s):  # ∫D: s²/2 − s³ + 3s⁴/4 − s⁵/5, increasing (B' = D >= 0)
    return s * s * (0.5 + s * (-1.0 + s * (0.75 - 0.2 * s)))


def _C(s):  # (1 − s)³ (1 + 3s), decreasing
    r = 1.0 - s
    return r * r * r * (1.0 + 3.0 * s)


def _D(s):  # s (1 − s)³, maximum at 1/4
    r = 1.0 - s
    return s * r * r * r


def _E(s):  # (1 − s)² (1 − 4s), minimum at 1/2
    r = 1.0 - s
    return r * r * (1.0 - 4.0 * s)


def _F(s):  # s (1 − s)², maximum at 1/3
    r = 1.0 - s
    return s * r * r


def stop_timing_enclosure(state0: TimingState, T, s_lo, s_hi) -> TimingState:
    """Intervals () enclosing γ_s, γ̇_s, γ̈_s for every τ ∈ [s_lo T, s_hi T] (0 <= s_lo <= s_hi <= 1).

    Each shape function of the stop law (see the comment above ``_A``) is bounded exactly
    over [s_lo, s_hi] from its monotone pieces (plus a rounding slack) and the law is then
    combined in outward-rounded interval arithmetic, so the enclosure is sound for any
    sign of a0 (v0 >= 0 is assumed, as for any forward motion).
    """
    g0, v0, a0 = state0.gamma, state0.gamma_dot, state0.gamma_ddot
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    lo = jnp.clip(jnp.asarray(s_lo, T.dtype), 0.0, 1.0)
    hi = jnp.clip(jnp.asarray(s_hi, T.dtype), 0.0, 1.0)
    A = Interval(_A(lo) - _POLY_SLACK, _A(hi) + _POLY_SLACK)
    B = Interval(_B(lo) - _POLY_SLACK, _B(hi) + _POLY_SLACK)
    C = Interval(_C(hi) - _POLY_SLACK, _C(lo) + _POLY_SLACK)
    D = _range(_D, lo, hi, (0.25,))
    E = _range(_E, lo, hi, (0.5,))
    F = _range(_F, lo, hi, (1.0 / 3.0,))
    a0T = iv.as_interval(a0) * T
    gamma = (A * v0 + B * a0T) * T + g0
    gd = C * v0 + D * a0T
    k = (iv.as_interval(v0) * 12.0) / T  # 12 v0 / T, rounded outward
    gdd = E * a0 - F * k
    return TimingState(gamma, gd, gdd)


def _P(u):  # ∫p0 = 5u⁴/2 − 3u⁵ + u⁶, increasing on [0, 1]
    return u**4 * (2.5 + u * (-3.0 + u))


def restart_timing(gamma0, t, t_n, t_ramp=0.5) -> TimingState:
    """The restart law: γ̇ ramps from 0 to 1 / t_n over ``t_ramp`` (s), then nominal.

    γ̇(t) = p(t / t_ramp) / t_n with the quintic blend p (so γ̈ = 0 at both ends of the
    ramp), γ(t) = γ0 + (t_ramp / t_n) P(t / t_ramp), P = ∫p = 5u⁴/2 − 3u⁵ + u⁶; after the
    ramp γ grows at 1 / t_n; at γ = 1 the motion is over (γ held, γ̇ = γ̈ = 0). ``t`` is
    the time since the restart began (s), clamped at 0.
    """
    t = jnp.asarray(t, dtype=jnp.result_type(t, float))
    t = jnp.maximum(t, 0.0)
    t_n = jnp.asarray(t_n, t.dtype)
    t_ramp = jnp.asarray(t_ramp, t.dtype)
    u = jnp.clip(t / t_ramp, 0.0, 1.0)
    g = gamma0 + (t_ramp / t_n) * _P(u) + jnp.maximum(t - t_ramp, 0.0) / t_n
    gd = _p0(u) / t_n
    gdd = _p1(u) / (t_ramp * t_n)
    done = g >= 1.0
    return TimingState(jnp.minimum(g, 1.0), jnp.where(done, 0.0, gd), jnp.where(done, 0.0, gdd))


# --------------------------------------------------------------------------------------
# Random tasks
# --------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """How random tasks are drawn (all fields static).

    n_waypoints: W random waypoints after the ready pose.
    segment_time: s per quintic segment (t_n = W * segment_time).
    ready: the start pose (rad), or None for the middle of the joint ranges; the default
      is Franka's ready pose, so other robots must pass their own (or None).
    joint_box: (lo, hi) tuples (n,) (rad) that waypoints are drawn in, or None for the
      joint ranges; inside them, limit_margin rad is kept free at both ends.
    limit_margin: rad kept free at both ends of every joint range.
    candidates: waypoint sets drawn at once (the velocity test is analytic and cheap).
    torque_candidates: how many velocity-feasible candidates get the torque test.
    check_points: torque samples per segment (endpoints included).
    velocity_scale, torque_scale: fractions of qd_max and tau_max the nominal motion may use.
    method: the ia_rnea method of the torque test.
    """

    n_waypoints: int = _static(default=5)
    segment_time: float = _static(default=2.0)
    ready: tuple[float, ...] | None = _static(default=PANDA_READY)
    joint_box: tuple[tuple[float, ...], tuple[float, ...]] | None = _static(default=None)
    limit_margin: float = _static(default=0.1)
    candidates: int = _static(default=2048)
    torque_candidates: int = _static(default=32)
    check_points: int = _static(default=33)
    velocity_scale: float = _static(default=1.0)
    torque_scale: float = _static(default=1.0)
    # The ia_rnea method that verifies a torque test; several (a tuple): each must pass.
    method: str | tuple[str, ...] = _static(default="regressor")

    def __post_init__(self):
        if self.n_waypoints < 1:
            raise ValueError(f"TaskConfig.n_waypoints = {self.n_waypoints}; need >= 1")
        if not (np.isfinite(self.segment_time) and self.segment_time > 0):
            raise ValueError(f"TaskConfig.segment_time = {self.segment_time!r}; need > 0 s")
        if not (np.isfinite(self.limit_margin) and self.limit_margin >= 0):
            raise ValueError(f"TaskConfig.limit_margin = {self.limit_margin!r}; need >= 0 rad")
        if self.candidates < 1 or self.torque_candidates < 1:
            raise ValueError("TaskConfig.candidates and torque_candidates must be >= 1")
        if self.check_points < 2:
            raise ValueError(f"TaskConfig.check_points = {self.check_points}; need >= 2")
        for f in ("velocity_scale", "torque_scale"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TaskConfig.{f} = {v!r}; need > 0")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TaskDraw:
    """A drawn path, whether it passed every test, and how many candidates did."""

    path: Path
    valid: jax.Array
    n_valid: jax.Array


def _ready_pose(robot, cfg: TaskConfig):
    if cfg.ready is None:
        return 0.5 * (robot.q_lo + robot.q_hi)
    if len(cfg.ready) != robot.n:
        raise ValueError(
            f"TaskConfig.ready has {len(cfg.ready)} joints but the robot '{robot.name}' has "
            f"{robot.n}; the default is the Panda's ready pose, pass ready=None (mid-range) "
            "or your robot's own"
        )
    return jnp.asarray(cfg.ready, dtype=robot.q_lo.dtype)


def _joint_box(robot, cfg: TaskConfig):
    """(lo, hi) (n,) the waypoints' box, before the limit margin."""
    if cfg.joint_box is None:
        return robot.q_lo, robot.q_hi
    lo, hi = (jnp.asarray(x, dtype=robot.q_lo.dtype) for x in cfg.joint_box)
    if lo.shape != (robot.n,) or hi.shape != (robot.n,):
        raise ValueError(
            f"TaskConfig.joint_box has {lo.shape[0]} joints but the robot '{robot.name}' has "
            f"{robot.n}"
        )
    return lo, hi


def _segment_states(w: jax.Array, segment_time, points: int):
    """Nominal (q, q̇, q̈) at ``points`` instants of each segment: each (W, points, n)."""
    u = jnp.linspace(0.0, 1.0, points, dtype=w.dtype)[None, :, None]
    w0 = w[:-1, None, :]
    d = (w[1:] - w[:-1])[:, None, :]
    q = w0 + d * _p0(u)
    qd = d * _p1(u) / segment_time
    qdd = d * _p2(u) / segment_time**2
    return q, qd, qdd


def sample_task(key: jax.Array, robot, box, cfg: TaskConfig | None = None) -> TaskDraw:
    """Draws a task by vectorised rejection; jit/vmap-compatible (no eager checks).

    ``cfg.candidates`` sets of W waypoints are drawn uniformly inside the joint ranges
    shrunk by ``cfg.limit_margin``. A candidate passes the velocity test when every
    segment's peak speed |Δq| p'(1/2) / segment_time (exact for the quintic) is within
    ``velocity_scale * qd_max``; the first ``torque_candidates`` that pass are checked for
    torque on ``check_points`` nominal states per segment with ``ia_rnea(box, ...,
    method=cfg.method)`` (max(|lo|, |hi|) <= torque_scale * tau_max; each method of a
    tuple) and the first that passes both is taken.
    ``box`` should be the widest uncertainty of the study, so the same task (same key)
    serves every payload bound; boxes stacked on a leading axis (a sweep over the
    uncertainty), and each method of a tuple ``cfg.method`` (a sweep over it), must each
    pass. If none passes, ``valid`` is False and the first candidate is returned.
    """
    from rssm_jax.dynamics import ia_rnea  # deferred: dynamics is only needed here

    cfg = TaskConfig() if cfg is None else cfg
    n = robot.n
    cands = task_candidates(key, robot, cfg)
    full = cands.waypoints
    peak = jnp.abs(jnp.diff(full, axis=1)) * (P1_MAX / cfg.segment_time)
    vel_ok = jnp.all(peak <= cfg.velocity_scale * robot.qd_max, axis=(1, 2))
    M = min(cfg.torque_candidates, cfg.candidates)
    idx = jnp.nonzero(vel_ok, size=M, fill_value=0)[0]
    picked = full[idx]  # (M, W + 1, n)

    methods = (cfg.method,) if isinstance(cfg.method, str) else cfg.method

    def torque_ok(w, box):
        q, qd, qdd = _segment_states(w, cfg.segment_time, cfg.check_points)
        flat = lambda x: x.reshape(-1, n)
        ok = []
        for m in methods:
            tau = jax.vmap(lambda a, b, c, m=m: ia_rnea(box, a, b, c, method=m))(
                flat(q), flat(qd), flat(qdd)
            )
            ok.append(jnp.all(iv.abs_max(tau) <= cfg.torque_scale * box.nominal.tau_max))
        return functools.reduce(jnp.logical_and, ok)

    if box.mass.lo.ndim == 1:
        ok_torque = jax.lax.map(lambda w: torque_ok(w, box), picked)
    else:  # boxes stacked: the task must pass under each
        ok_torque = jax.lax.map(lambda w: jnp.all(jax.vmap(lambda b: torque_ok(w, b))(box)),
                                picked)
    ok = vel_ok[idx] & ok_torque
    first = jnp.argmax(ok)
    path = jax.tree.map(lambda x: x[idx[first]], cands)
    return TaskDraw(path, ok[first], jnp.sum(ok))


def task_candidates(key: jax.Array, robot, cfg: TaskConfig | None = None) -> Path:
    """The ``cfg.candidates`` paths (C,) that :func:`sample_task` draws a task from,
    before its tests: the ready pose, then W waypoints uniform inside the joint ranges
    shrunk by ``cfg.limit_margin``."""
    cfg = TaskConfig() if cfg is None else cfg
    C, W, n = cfg.candidates, cfg.n_waypoints, robot.n
    dtype = robot.q_lo.dtype
    ready = _ready_pose(robot, cfg)
    box_lo, box_hi = _joint_box(robot, cfg)
    lo = box_lo + cfg.limit_margin
    hi = box_hi - cfg.limit_margin
    u = jax.random.uniform(key, (C, W, n), dtype=dtype)
    cand = lo + u * (hi - lo)
    full = jnp.concatenate([jnp.broadcast_to(ready, (C, 1, n)), cand], axis=1)
    return Path(full, jnp.full((C,), cfg.segment_time, dtype))


def random_task(key: jax.Array, robot, box, cfg: TaskConfig | None = None) -> Path:
    """A random task :class:`Path` that respects velocity and (under ``box``) torque limits.

    See :func:`sample_task` for the rejection scheme. Called eagerly, it raises a
    ValueError naming the problem when the ready pose is outside the joint ranges or no
    candidate passed (raise ``cfg.candidates`` or relax the limits). Under jit/vmap no
    check is possible: use :func:`sample_task` and its ``valid`` flag there.
    """
    cfg = TaskConfig() if cfg is None else cfg
    eager = concrete(key, robot, box)
    if eager:
        ready = np.asarray(_ready_pose(robot, cfg))
        box_lo, box_hi = (np.asarray(x) for x in _joint_box(robot, cfg))
        lo = box_lo + cfg.limit_margin
        hi = box_hi - cfg.limit_margin
        if np.any(lo > hi):
            raise ValueError(
                f"random_task: limit_margin = {cfg.limit_margin} rad leaves an empty range "
                f"for joints {np.nonzero(lo > hi)[0].tolist()}"
            )
        bad = (ready < np.asarray(robot.q_lo)) | (ready > np.asarray(robot.q_hi))
        if np.any(bad):
            raise ValueError(
                f"random_task: the ready pose is outside the joint ranges at joints "
                f"{np.nonzero(bad)[0].tolist()}"
            )
    draw = _sample_task_jit(key, robot, box, cfg)
    if eager and not bool(draw.valid):
        raise ValueError(
            f"random_task: none of {cfg.candidates} candidates (torque-tested: "
            f"{cfg.torque_candidates}) met the velocity and torque limits; raise "
            "TaskConfig.candidates / torque_candidates or lower the uncertainty"
        )
    return draw.path


_sample_task_jit = jax.jit(sample_task)
