"""The stop-time problem (paper eq. 9-10, ``docs/design.md`` §5) and its batched solver.

Given a path, the timing state (γ*, γ̇*, γ̈*) at t* and a dynamic model, the stop time T
(s) is the shortest stop of the law of eq. 3 whose joint torques stay inside τ_max for
every robot in the model, found as

    minimise  w0 T + w1 |T − T_prev|   s.t.   m(T) <= 0,   T ∈ [t_min, t_wc],

with the margin m(T) = max over the stop and the joints of max(|τ̲_i|, |τ̄_i|) / τ_max,i − 1,
folded together with the no-reversal condition 4 v0 + a0 T >= 0 (:func:`stop_margin`).

The model is a :class:`~rssm_jax.robot.ParamBox` (interval torques from ``ia_rnea``: the
paper's Case 1) or a :class:`~rssm_jax.robot.RobotModel` (nominal point torques from
``rnea``: the paper's Case 2). Two ways to check "along the whole stop":

``samples``
    K instants s_k = k / (K − 1) of the normalised stop time, endpoints included.
``continuous``
    K sub-intervals [k / K, (k + 1) / K] of it; γ, γ̇, γ̈ are enclosed over each, then
    the path over the γ-range (Q, Q', Q'') and the torques over the interval states that
    result: m(T) <= 0 certifies every instant of the stop. By default (``corners``) the
    torque's affine dependence on (γ̇², γ̈) is bounded exactly at the four corners of
    their box; ``corners=False`` is eq. 4 in plain interval arithmetic (looser).

Solver (:func:`stop_time`), jit- and vmap-compatible (its loops are ``while_loop``s, so
a vmapped batch runs each as long as its slowest lane):

1. grid: m on ``grid`` log-spaced T in [t_min, t_wc] and at T_prev. The reference path
   (``screen=0``) evaluates every grid point in full. The default screened search gives
   the same result with ~4-5× fewer torque evaluations when eq. 9 increases with T
   (w1 < w0, one bracket): it needs only the first feasible grid point and its lower
   neighbour, so each grid point below t_wc is first screened by one sample near the
   peak deceleration (a positive sample proves it infeasible) and only the unscreened
   points are evaluated in full, lowest first; the screen, this search, the margins it
   still needs and step 2 are then one ``while_loop`` whose passes each
   evaluate K samples (:func:`_solve_screened`);
2. Newton steps with the secant's slope (regula falsi) on the sign-change brackets of
   the grid (the ``n_brackets`` whose best possible objective is lowest): on m = 0 in
   1/T (where the dominant inertial term ∝ 1/T is linear), each point aimed ``tol / 2``
   past the root of the chord through the bracket's ends on the feasible side (bisection
   when that leaves the bracket) and replacing the end of its sign; each bracket keeps
   its best feasible point, and stops once converged (most lanes converge at the first
   step). The chord needs no derivative, so a pass evaluates K samples and nothing else;
3. eq. 9 over all feasible candidates (refined bracket ends, feasible grid points,
   T_prev when feasible), the best returned;
4. nothing feasible: t_wc with ``feasible=False``.

The returned T always has m(T) <= 0 (as computed, outward rounding on by default) when
feasible.

Restarts (:func:`restart_time`): the same solver times the restart ramp of
:func:`~rssm_jax.trajectory.restart_timing` from rest (γ̇ from 0 to 1 / t_n in T): the
shortest ramp whose torques stay inside the limits, searched on scale × [t_min, t_wc]
with scale = t_ramp_min / t_min (a :class:`Transition` carries which law a lane times,
so one batched solve serves runs that stop and runs that restart). The ramp is solved
because a ramp of fixed duration from a pose near the gravity limit can demand more than
τ_max; the solved ramp is torque-feasible at its samples. In ``continuous`` mode a ramp
is still checked at its K samples, not certified over sub-intervals, because a ramp covers
about ten times the γ-range of a stop and over such a range the enclosure of q alone is
too wide for any ramp to certify. The stop, which is what keeps the human safe, keeps
its certificate.

Bad input, documented: T <= 0, T_prev outside [t_min, t_wc], γ* outside [0, 1], γ̇* < 0,
or a non-finite value in the state, T, T_prev or the path raise a ValueError naming it
when the inputs are concrete (eager calls); under jit/vmap (tracers) no error can be
raised and the result is NaN-free: :func:`stop_margin` gives +inf and :func:`stop_time`
gives ``StopTimeResult(ts=t_wc, margin=+inf, feasible=False, iters=0)``.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax import interval as iv
from rssm_jax._util import concrete, concrete_fields, select
from rssm_jax._util import static as _static
from rssm_jax.dynamics import METHODS, ia_friction, ia_rnea, pi_of, rnea
from rssm_jax.interval import Interval
from rssm_jax.robot import ParamBox, RobotModel, pi_to_inertial
from rssm_jax.trajectory import (
    Path,
    TimingState,
    joint_state,
    path_eval,
    restart_timing,
    stop_timing,
    stop_timing_enclosure,
)

__all__ = [
    "StopTimeConfig",
    "StopTimeResult",
    "Transition",
    "MODES",
    "stop_margin",
    "stop_objective",
    "stop_time",
    "stop_transition",
    "restart_margin",
    "restart_time",
    "restart_transition",
    "transition_time",
    "valid_inputs",
]

MODES = ("samples", "continuous")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class StopTimeConfig:
    """Settings of the stop-time problem and solver (all static, so one jit per config).

    grid: log-spaced T on [t_min, t_wc] (s) for the global search.
    samples: K stop samples (``samples``) or sub-intervals (``continuous``).
    newton_iters: margin evaluations per refined bracket (step 2).
    tol: s; step 2 aims tol / 2 past the chord's root and stops once a feasible point is
      within tol of the root of the chord through it (:func:`_newton_step`).
    w0, w1: weights of eq. 9. mode: "samples" or "continuous".
    method: the ``ia_rnea`` method for a ParamBox model.
    brackets: brackets refined; None picks 1 when w1 <= w0 (then eq. 9 increases with T
      and only the lowest bracket can hold the optimum) and 2 otherwise (both sides of
      T_prev).
    vectorize: evaluate the candidates (grid, samples, corners) with ``vmap`` (True) or
      ``lax.map`` (False, one at a time: less memory for very large batches). The results
      agree to rounding.
    corners: the continuous mode's corner form (module docstring).
    screen: samples per grid point in the screened grid search (solver step 1 in the
      module docstring); 0 evaluates every grid point in full (the reference path).
      Same result either way; the screen applies when n_brackets == 1 and w1 < w0.
    rounding: the interval torques rounded outward (False drops floating-point error
      from the certificate, for speed studies only).
    torque_reserve: the fraction of every τ_max that stops and restarts leave free for
      the tracking loop's feedback (the planned torque bound must stay within
      (1 − torque_reserve) τ_max).
    """

    grid: int = _static(default=32)
    t_min: float = _static(default=0.005)
    t_wc: float = _static(default=0.5)
    samples: int = _static(default=16)
    newton_iters: int = _static(default=4)
    tol: float = _static(default=1e-4)
    w0: float = _static(default=1.0)
    w1: float = _static(default=0.1)
    mode: str = _static(default="samples")
    method: str = _static(default="regressor")
    brackets: int | None = _static(default=None)
    vectorize: bool = _static(default=True)
    corners: bool = _static(default=True)
    screen: int = _static(default=1)
    rounding: bool = _static(default=True)
    torque_reserve: float = _static(default=0.0)

    def __post_init__(self):
        if self.grid < 2:
            raise ValueError(f"StopTimeConfig.grid = {self.grid}; need >= 2")
        if not (np.isfinite(self.t_min) and np.isfinite(self.t_wc) and 0 < self.t_min < self.t_wc):
            raise ValueError(
                f"StopTimeConfig: need 0 < t_min < t_wc (s), got t_min={self.t_min!r}, "
                f"t_wc={self.t_wc!r}"
            )
        if self.samples < 2:
            raise ValueError(f"StopTimeConfig.samples = {self.samples}; need >= 2")
        if self.newton_iters < 0:
            raise ValueError(f"StopTimeConfig.newton_iters = {self.newton_iters}; need >= 0")
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"StopTimeConfig.tol = {self.tol!r}; need > 0 s")
        if not (np.isfinite(self.w0) and self.w0 > 0 and np.isfinite(self.w1) and self.w1 >= 0):
            raise ValueError(f"StopTimeConfig: need w0 > 0, w1 >= 0, got {self.w0}, {self.w1}")
        if self.mode not in MODES:
            raise ValueError(f"StopTimeConfig.mode = {self.mode!r}; one of {MODES}")
        if self.method not in METHODS:
            raise ValueError(f"StopTimeConfig.method = {self.method!r}; one of {METHODS}")
        if not 0 <= self.screen <= self.samples:
            raise ValueError(
                f"StopTimeConfig.screen = {self.screen}; need 0 <= screen <= samples "
                f"({self.samples})"
            )
        if not 0.0 <= self.torque_reserve < 1.0:
            raise ValueError(
                f"StopTimeConfig.torque_reserve = {self.torque_reserve!r}; need 0 <= it < 1"
            )
        if self.brackets is not None and self.brackets < 1:
            raise ValueError(f"StopTimeConfig.brackets = {self.brackets}; need >= 1 or None")
        # The solver's shape, fixed here from the numbers, so that a batch may vary w0 and
        # w1 per lane (as tracers) among configs of the same shape.
        b = self.brackets if self.brackets is not None else (1 if self.w1 <= self.w0 else 2)
        b = min(b, self.grid - 1)
        object.__setattr__(self, "_shape", (b, self.screen > 0 and b == 1 and self.w1 < self.w0))

    @property
    def screened(self) -> bool:
        """Whether :func:`stop_time` takes the screened grid search."""
        return self._shape[1]

    @property
    def n_brackets(self) -> int:
        return self._shape[0]

    def grid_points(self, dtype=jnp.float64) -> jax.Array:
        """The (grid,) log-spaced stop times (s), exactly t_min first and t_wc last."""
        j = jnp.arange(self.grid, dtype=dtype) / (self.grid - 1)
        T = self.t_min * (self.t_wc / self.t_min) ** j
        return T.at[0].set(self.t_min).at[-1].set(self.t_wc)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class StopTimeResult:
    """ts: () s; margin: () m(ts) (<= 0 when feasible); feasible: () bool;
    iters: () int, step 2's evaluations spent over the refined brackets."""

    ts: jax.Array
    margin: jax.Array
    feasible: jax.Array
    iters: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Transition:
    """The timing law a solve is about; every leaf is () and may vary across a vmapped
    batch, so one solve serves runs that stop and runs that restart.

    state: the timing where the law begins (at t* for a stop; a restart starts at rest at
      state.gamma, the rest of the state unused).
    restart: () bool; False: the stop law of eq. 3 lasting T; True: the restart ramp of
      :func:`~rssm_jax.trajectory.restart_timing` (γ̇ from 0 to 1 / t_n in T).
    t_n: () s, the task's nominal duration (restart only).
    scale: () the durations searched are scale × [t_min, t_wc] (1 for a stop).
    """

    state: TimingState
    restart: jax.Array
    t_n: jax.Array
    scale: jax.Array


def stop_transition(state: TimingState) -> Transition:
    """The stop law of eq. 3 from ``state`` (the timing at t*)."""
    g = jnp.asarray(state.gamma, dtype=jnp.result_type(state.gamma, float))
    one = jnp.ones_like(g)
    return Transition(state, jnp.zeros(g.shape, bool), one, one)


def restart_transition(gamma0, t_n, t_ramp_min, cfg: StopTimeConfig) -> Transition:
    """The restart ramp from rest at γ0, its duration searched on [t_ramp_min,
    t_ramp_min t_wc / t_min] (s); t_n (s) the task's nominal duration."""
    g = jnp.asarray(gamma0, dtype=jnp.result_type(gamma0, float))
    z = jnp.zeros_like(g)
    return Transition(
        TimingState(g, z, z),
        jnp.ones(g.shape, bool),
        jnp.asarray(t_n, g.dtype) + z,
        jnp.asarray(t_ramp_min, g.dtype) / cfg.t_min + z,
    )


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------


def valid_inputs(path: Path, state: TimingState, T=None, ts_prev=None, cfg=None) -> jax.Array:
    """() bool: the path is finite, 0 <= γ* <= 1, γ̇* >= 0, all finite, T > 0 (if given),
    T_prev finite in [t_min, t_wc] (if given). jit-compatible."""
    ok = jnp.all(jnp.isfinite(path.waypoints)) & jnp.isfinite(path.segment_time)
    ok &= path.segment_time > 0
    g, gd, gdd = state.gamma, state.gamma_dot, state.gamma_ddot
    ok &= jnp.isfinite(g) & jnp.isfinite(gd) & jnp.isfinite(gdd)
    ok &= (g >= 0.0) & (g <= 1.0) & (gd >= 0.0)
    if T is not None:
        ok &= jnp.isfinite(T) & (T > 0.0)
    if ts_prev is not None:
        ok &= jnp.isfinite(ts_prev) & (ts_prev >= cfg.t_min) & (ts_prev <= cfg.t_wc)
    return ok


def _raise_if_invalid(fn, path, state, T=None, ts_prev=None, cfg=None):
    """Eager checks with messages; a no-op on tracers (see the module docstring)."""
    if not concrete(path, state, T, ts_prev):
        return
    w = np.asarray(path.waypoints)
    if w.ndim != 2:
        raise ValueError(f"{fn}: path.waypoints must be (W + 1, n), got {w.shape}; vmap batches")
    if not np.all(np.isfinite(w)):
        raise ValueError(f"{fn}: the path's waypoints contain a non-finite value")
    st = float(path.segment_time)
    if not (np.isfinite(st) and st > 0):
        raise ValueError(f"{fn}: path.segment_time = {st!r} s; need a finite value > 0")
    for name, x in (
        ("gamma", state.gamma),
        ("gamma_dot", state.gamma_dot),
        ("gamma_ddot", state.gamma_ddot),
    ):
        x = np.asarray(x)
        if x.shape != ():
            raise ValueError(f"{fn}: state.{name} must be a scalar, got shape {x.shape}; vmap")
        if not np.isfinite(x):
            raise ValueError(f"{fn}: state.{name} = {float(x)!r} is not finite")
    g = float(state.gamma)
    if not 0.0 <= g <= 1.0:
        raise ValueError(f"{fn}: state.gamma = {g!r} is outside the path's range [0, 1]")
    if float(state.gamma_dot) < 0.0:
        raise ValueError(
            f"{fn}: state.gamma_dot = {float(state.gamma_dot)!r} < 0 (moving backwards "
            "along the path); the stop law needs gamma_dot >= 0"
        )
    if T is not None:
        Tf = np.asarray(T)
        if Tf.shape != ():
            raise ValueError(f"{fn}: T must be a scalar, got shape {Tf.shape}; vmap")
        Tf = float(Tf)
        if not (np.isfinite(Tf) and Tf > 0):
            raise ValueError(f"{fn}: stop time T = {Tf!r} s; need a finite T > 0")
    if ts_prev is not None:
        tp = np.asarray(ts_prev)
        if tp.shape != ():
            raise ValueError(f"{fn}: ts_prev must be a scalar, got shape {tp.shape}; vmap")
        tp = float(tp)
        if not np.isfinite(tp):
            raise ValueError(f"{fn}: ts_prev = {tp!r} is not finite")
        if not cfg.t_min <= tp <= cfg.t_wc:
            raise ValueError(
                f"{fn}: ts_prev = {tp!r} s is outside [t_min, t_wc] = "
                f"[{cfg.t_min}, {cfg.t_wc}] s (use t_wc at the first check)"
            )


def _valid_transition(path: Path, tr: Transition, ts_prev=None, cfg=None) -> jax.Array:
    ok = valid_inputs(path, tr.state, ts_prev=ts_prev, cfg=cfg)
    ok &= jnp.isfinite(tr.t_n) & (tr.t_n > 0) & jnp.isfinite(tr.scale) & (tr.scale > 0)
    return ok


def _sanitise_transition(path: Path, tr: Transition, ok):
    """:func:`_sanitise` for a Transition: harmless t_n and scale in masked-out lanes too."""
    path, state = _sanitise(path, tr.state, ok)
    one = lambda x: jnp.where(ok, x, 1.0)
    return path, dataclasses.replace(tr, state=state, t_n=one(tr.t_n), scale=one(tr.scale))


def _sanitise(path: Path, state: TimingState, ok):
    """Replaces bad values by harmless ones so that masked-out lanes stay NaN-free."""
    w = jnp.where(jnp.isfinite(path.waypoints), path.waypoints, 0.0)
    st = jnp.where(
        jnp.isfinite(path.segment_time) & (path.segment_time > 0), path.segment_time, 1.0
    )
    z = jnp.zeros_like(state.gamma)
    return Path(w, st), select(ok, state, TimingState(z, z, z))


# --------------------------------------------------------------------------------------
# Margin
# --------------------------------------------------------------------------------------


def _point_box(robot: RobotModel) -> ParamBox:
    """A degenerate ParamBox of a point robot, for its torques over interval states.

    The payload is merged rigidly into the last link (as ``rnea`` does through π), so the
    box needs no payload fields of its own.
    """
    pi = pi_of(robot)
    mass, com, inertia = pi_to_inertial(pi)
    a = iv.as_interval
    zero = jnp.zeros((), robot.mass.dtype)
    return ParamBox(
        nominal=robot,
        mass=a(mass),
        com=a(com),
        inertia=a(inertia),
        fv=a(robot.fv),
        fc=a(robot.fc),
        payload_mass=a(zero),
        payload_com=jnp.zeros(3, zero.dtype),
        payload_gyration=zero,
        pi=a(pi),
        armature=None if robot.armature is None else a(robot.armature),
    )


def _torque_ratio(model, q, qd, qdd, method: str) -> jax.Array:
    """Max over joints of the torque magnitude bound / τ_max (dimensionless)."""
    if isinstance(model, ParamBox):
        tau = ia_rnea(model, q, qd, qdd, method=method)
        return jnp.max(iv.abs_max(tau) / model.nominal.tau_max)
    if isinstance(q, Interval):
        tau = ia_rnea(_point_box(model), q, qd, qdd, method=method)
        return jnp.max(iv.abs_max(tau) / model.tau_max)
    return jnp.max(jnp.abs(rnea(model, q, qd, qdd)) / model.tau_max)


def _reversal_margin(state: TimingState, T):
    """−(4 v0 + a0 T) / (4 v0 + |a0| T): <= 0 iff the stop never reverses, in [−1, 1]."""
    v0, a0 = state.gamma_dot, state.gamma_ddot
    num = 4.0 * v0 + a0 * T
    den = 4.0 * v0 + jnp.abs(a0) * T + jnp.finfo(jnp.result_type(T)).tiny
    return -num / den


def _law_timing(tr: Transition, T, s):
    """The timing s T (s) into the transition of duration T."""
    stop = stop_timing(tr.state, T, s * T)
    ramp = restart_timing(tr.state.gamma, s * T, tr.t_n, T)
    return select(tr.restart, ramp, stop)


def _law_enclosure(tr: Transition, T, s_lo, s_hi, s_k):
    """Interval timing over [s_lo T, s_hi T] of a stop of duration T; for a restart the
    point timing at s_k T as a degenerate interval (see the module docstring)."""
    stop = stop_timing_enclosure(tr.state, T, s_lo, s_hi)
    ramp = jax.tree.map(iv.as_interval, _law_timing(tr, T, s_k))
    return select(tr.restart, ramp, stop)


def _ratio_at(cfg: StopTimeConfig, model, path: Path, tr: Transition, T, k):
    """Torque ratio () of sample k (``samples``) or sub-interval k (``continuous``) of
    the transition lasting T (s)."""
    K = cfg.samples
    k = jnp.asarray(k, dtype=jnp.result_type(T, float))
    if cfg.mode == "samples":
        timing = _law_timing(tr, T, k / (K - 1))
        ratio = _torque_ratio(model, *joint_state(path, timing), cfg.method)
    else:
        timing = _law_enclosure(tr, T, k / K, (k + 1.0) / K, k / (K - 1))
        if not cfg.corners:
            ratio = _torque_ratio(model, *joint_state(path, timing), cfg.method)
        else:
            ratio = _continuous_ratio(cfg, model, path, timing)
    if cfg.torque_reserve:
        ratio = ratio / (1.0 - cfg.torque_reserve)
    return ratio


def _sqrt_enclosure(u):
    """[√u] for u >= 0 (sqrt is correctly rounded: one ulp each way covers it); the
    double where keeps the derivative finite at u = 0."""
    pos = u > 0
    r = jnp.where(pos, jnp.sqrt(jnp.where(pos, u, 1.0)), 0.0)
    if iv.rounding_enabled():
        return Interval(jnp.maximum(jnp.nextafter(r, -jnp.inf), 0.0), jnp.nextafter(r, jnp.inf))
    return Interval(r, r)


def _continuous_ratio(cfg: StopTimeConfig, model, path: Path, timing: TimingState):
    """Torque ratio () over every instant of a sub-interval, ``timing`` its enclosure.

    For a fixed γ (so fixed q, q', q'') and fixed parameters, the rigid-body torque along
    the stop, M(q) (q'' γ̇² + q' γ̈) + c(q, q') γ̇² + g(q), is affine in (u, v) = (γ̇², γ̈);
    over the box U × V that encloses (γ̇², γ̈) on the sub-interval its extremes lie at the
    four corners. At a corner (u_c, v_c) the state (q, q' √u_c, q'' u_c + q' v_c) lies in
    the interval state (Q, Q' [√u_c], Q'' u_c + Q' v_c), Q, Q', Q'' the path over the
    sub-interval's γ-range, so ``ia_rnea`` there (friction off) bounds it for every γ and
    every parameter in the box; friction, which depends on γ̇ alone, is added as
    ``ia_friction`` over Q' [γ̇]. Unlike eq. 4 in plain interval arithmetic this keeps the
    large swing of γ̈ across a sub-interval from widening q̈ and the torque independently.
    """
    box = model if isinstance(model, ParamBox) else _point_box(model)
    zero = iv.as_interval(jnp.zeros_like(box.nominal.fv))
    rigid = dataclasses.replace(box, fv=zero, fc=zero)
    q, dq, ddq = path_eval(path, iv.as_interval(timing.gamma))
    gd = iv.as_interval(timing.gamma_dot)
    u, v = iv.square(gd), iv.as_interval(timing.gamma_ddot)
    cu = jnp.stack([u.lo, u.lo, u.hi, u.hi])
    cv = jnp.stack([v.lo, v.hi, v.lo, v.hi])

    def corner(uv):
        uc, vc = uv
        tau = ia_rnea(rigid, q, dq * _sqrt_enclosure(uc), ddq * uc + dq * vc, cfg.method)
        return tau.lo, tau.hi

    lo, hi = _map(cfg, corner, (cu, cv))
    friction = ia_friction(box.fv, box.fc, dq * gd)
    tau = Interval(jnp.min(lo, axis=0), jnp.max(hi, axis=0)) + friction
    return jnp.max(iv.abs_max(tau) / box.nominal.tau_max)


def _map(cfg: StopTimeConfig, f, xs):
    return jax.vmap(f)(xs) if cfg.vectorize else jax.lax.map(f, xs)


def _reversal(tr: Transition, T):
    # A restart ramp never reverses: γ̇ = p0 / t_n >= 0.
    return jnp.where(tr.restart, -1.0, _reversal_margin(tr.state, T))


def _pieces(cfg: StopTimeConfig, model, path: Path, tr: Transition, x):
    """(K + 1,) the pieces whose maximum is the margin at the solver's x (duration
    x · tr.scale): K torque ratios − 1, reversal."""
    T = x * tr.scale
    ks = jnp.arange(cfg.samples)
    ratio = _map(cfg, lambda k: _ratio_at(cfg, model, path, tr, T, k), ks)
    return jnp.concatenate([ratio - 1.0, _reversal(tr, T)[None]])


def _piece_at(cfg, model, path, tr, x, j):
    """Piece j of :func:`_pieces` alone (j = K is the reversal condition)."""
    K = cfg.samples
    T = x * tr.scale
    r = _ratio_at(cfg, model, path, tr, T, jnp.minimum(j, K - 1)) - 1.0
    return jnp.where(j == K, _reversal(tr, T), r)


def _margin_impl(cfg: StopTimeConfig, model, path: Path, tr: Transition, x):
    return jnp.max(_pieces(cfg, model, path, tr, x))


def _active_tangent(cfg, primals, tangents, j):
    """Tangent of piece j, without outward rounding (nextafter has no derivative; the
    rounded and unrounded pieces differ by a few ulps)."""
    with iv.outward_rounding(False):
        _, dy = jax.jvp(lambda *a: _piece_at(cfg, *a, j), primals, tangents)
    return dy


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _margin(cfg, model, path, tr, x):
    return _margin_impl(cfg, model, path, tr, x)


@_margin.defjvp
def _margin_jvp(cfg, primals, tangents):
    # The derivative of a max is that of its active piece: one sample's jvp, not K.
    pieces = _pieces(cfg, *primals)
    return jnp.max(pieces), _active_tangent(cfg, primals, tangents, jnp.argmax(pieces))


def stop_margin(model, path: Path, state: TimingState, T, cfg: StopTimeConfig | None = None):
    """The stop margin m(T) (), dimensionless; m <= 0 means the stop of duration T (s) is
    torque-feasible and does not reverse along the path.

    model: ParamBox (interval torques; ``cfg.method`` of ia_rnea) or RobotModel (nominal
    torques by rnea). state: the TimingState at t*. ``cfg.mode`` selects samples or the
    continuous certificate. Differentiable in T (and the other inputs); the derivative is
    that of the margin without outward rounding. Bad input: see the module docstring.
    """
    cfg = StopTimeConfig() if cfg is None else cfg
    _check_model(model)
    _raise_if_invalid("stop_margin", path, state, T=T)
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    return _transition_margin(model, path, stop_transition(state), T, cfg)


def _transition_margin(model, path, tr: Transition, T, cfg):
    ok = _valid_transition(path, tr) & jnp.isfinite(T) & (T > 0.0)
    path_s, tr_s = _sanitise_transition(path, tr, ok)
    x = jnp.where(ok, T / tr_s.scale, cfg.t_wc)
    with iv.outward_rounding(cfg.rounding):
        m = _margin(cfg, model, path_s, tr_s, x)
    return jnp.where(ok, m, jnp.inf)


def restart_margin(model, path: Path, gamma0, T, t_n, cfg: StopTimeConfig | None = None):
    """The restart margin () for a ramp of T (s) from rest at γ0 (t_n: the task's
    nominal duration, s): m <= 0 means the ramp of :func:`~rssm_jax.trajectory.
    restart_timing` is torque-feasible for every robot of ``model``. As
    :func:`stop_margin` otherwise."""
    cfg = StopTimeConfig() if cfg is None else cfg
    _check_model(model)
    tr = restart_transition(gamma0, t_n, cfg.t_min, cfg)
    _raise_if_invalid("restart_margin", path, tr.state, T=T)
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    return _transition_margin(model, path, tr, T, cfg)


def _check_model(model):
    if not isinstance(model, ParamBox | RobotModel):
        raise TypeError(f"model must be a ParamBox or a RobotModel, got {type(model).__name__}")


def stop_objective(T, ts_prev, cfg: StopTimeConfig):
    """Eq. 9: w0 T + w1 |T − T_prev| (s)."""
    return cfg.w0 * T + cfg.w1 * jnp.abs(T - ts_prev)


# --------------------------------------------------------------------------------------
# Solver
# --------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class _Newton:
    """A bracket under refinement: t_inf and m_inf (infeasible end and its margin), t_fea
    and m_fea (feasible end and its margin), t (the next point to evaluate), done, n
    (evaluations spent)."""

    t_inf: jax.Array
    m_inf: jax.Array
    t_fea: jax.Array
    m_fea: jax.Array
    t: jax.Array
    done: jax.Array
    n: jax.Array


def _inside(t, a, b):
    return jnp.isfinite(t) & (t > jnp.minimum(a, b)) & (t < jnp.maximum(a, b))


def _propose(cfg, d, t_root, a, b):
    """``tol / 2`` past t_root on the feasible side (direction d) when that lies strictly
    inside (a, b), else the bisection of (a, b)."""
    t = t_root + d * (0.5 * cfg.tol)
    return jnp.where(_inside(t, a, b), t, 0.5 * (a + b))


def _chord_root(t_inf, t_fea, m_inf, m_fea):
    """The root of the chord in 1/T through the bracket's ends (s; NaN when the chord has
    none above 0): m is nearly linear in 1/T, its dominant inertial term ∝ 1/T."""
    xi, xf = 1.0 / t_inf, 1.0 / t_fea
    x = xi + (xf - xi) * m_inf / (m_inf - m_fea)
    return jnp.where(jnp.isfinite(x) & (x > 0), 1.0 / x, jnp.nan)


def _newton_start(cfg, t_inf, t_fea, m_inf, m_fea) -> _Newton:
    """The bracket (t_inf infeasible, t_fea feasible, s) and its first point, tol / 2 past
    the chord's root."""
    d = jnp.sign(t_fea - t_inf)
    t0 = _propose(cfg, d, _chord_root(t_inf, t_fea, m_inf, m_fea), t_inf, t_fea)
    return _Newton(t_inf, m_inf, t_fea, m_fea, t0, jnp.abs(t_fea - t_inf) <= cfg.tol,
                   jnp.zeros((), jnp.int32))


def _newton_step(cfg, b: _Newton, m) -> _Newton:
    """One safeguarded Newton step with the secant's slope on m = 0 in 1/T: b.t, whose
    margin (outward rounded) is m, replaces the bracket's end of its sign, and the next
    point lies tol / 2 past the new chord's root; a converged bracket is kept as it is.

    Converged: the bracket is within tol, or b.t is feasible and within tol of the chord's
    root. Where m is convex in 1/T that root lies between the true root and b.t, so the
    test can stop a little early: the point kept is feasible and at most tol plus the
    chord's error past the root."""
    tol, t = cfg.tol, b.t
    d = jnp.sign(b.t_fea - b.t_inf)
    feas = m <= 0.0
    t_inf = jnp.where(feas, b.t_inf, t)
    m_inf = jnp.where(feas, b.m_inf, m)
    t_fea = jnp.where(feas, t, b.t_fea)
    m_fea = jnp.where(feas, m, b.m_fea)
    t_root = _chord_root(t_inf, t_fea, m_inf, m_fea)
    t_next = _propose(cfg, d, t_root, t_inf, t_fea)
    conv = (jnp.abs(t_fea - t_inf) <= tol) | (
        feas & jnp.isfinite(t_root) & (d * (t - t_root) >= 0) & (d * (t - t_root) <= tol)
    )
    new = _Newton(t_inf, m_inf, t_fea, m_fea, t_next, conv, b.n + 1)
    return select(b.done, b, new)


def _refine(cfg, model, path, tr, t_inf, t_fea, m_inf, m_fea):
    """Step 2 on one bracket (t_inf infeasible, t_fea feasible ends, s).

    Returns the best feasible point found, its margin and the evaluations spent. Margins
    are outward rounded (so feasibility is as sound as the grid's); every proposal lies
    strictly inside the current bracket.
    """

    def body(b):
        return _newton_step(cfg, b, _margin_impl(cfg, model, path, tr, b.t))

    # A while loop, not a fixed count: a converged bracket changes nothing, and a batch
    # stops as soon as all of its brackets have converged (most do in one step).
    b = jax.lax.while_loop(
        lambda b: ~b.done & (b.n < cfg.newton_iters), body,
        _newton_start(cfg, t_inf, t_fea, m_inf, m_fea),
    )
    return b.t_fea, b.m_fea, b.n


def _solve(model, path, tr: Transition, ts_prev, cfg: StopTimeConfig, active=True):
    """The solve in the solver's units x ∈ [t_min, t_wc] (duration x · tr.scale); ts_prev
    in those units too. Returns ts in seconds. Lanes with ``active`` False are flagged
    infeasible and skip the searches that loop."""
    with iv.outward_rounding(cfg.rounding):
        return _solve_rounded(model, path, tr, ts_prev, cfg, active)


def _solve_rounded(model, path, tr: Transition, ts_prev, cfg: StopTimeConfig, active):
    ts_prev = jnp.asarray(ts_prev, dtype=jnp.result_type(ts_prev, float))
    dtype = ts_prev.dtype
    ok = _valid_transition(path, tr, ts_prev=ts_prev, cfg=cfg) & active
    path, tr = _sanitise_transition(path, tr, ok)
    ts_prev = jnp.where(ok, ts_prev, cfg.t_wc)
    if cfg.screened:
        return _solve_screened(model, path, tr, ts_prev, cfg, ok)
    margin = functools.partial(_margin, cfg, model, path, tr)

    # 1. grid (and T_prev), outward rounding on.
    Tg = cfg.grid_points(dtype)
    m_all = _map(cfg, margin, jnp.concatenate([Tg, ts_prev[None]]))
    mg, m_prev = m_all[:-1], m_all[-1]
    fg = mg <= 0.0

    # 2. brackets: the n_brackets sign changes with the lowest objective lower bound
    #    (eq. 9 is convex in T, so its minimum over [a, b] is at clip(T_prev, a, b)).
    change = fg[:-1] != fg[1:]
    a, b = Tg[:-1], Tg[1:]
    lb = jnp.where(change, stop_objective(jnp.clip(ts_prev, a, b), ts_prev, cfg), jnp.inf)
    _, sel = jax.lax.top_k(-lb, cfg.n_brackets)
    has = change[sel]
    lo_fea = fg[sel + 1]  # is the upper end the feasible one?
    t_fea = jnp.where(lo_fea, Tg[sel + 1], Tg[sel])
    t_inf = jnp.where(lo_fea, Tg[sel], Tg[sel + 1])
    m_fea = jnp.where(lo_fea, mg[sel + 1], mg[sel])
    m_inf = jnp.where(lo_fea, mg[sel], mg[sel + 1])
    # Lanes without a bracket get a harmless, zero-width one (they are masked below).
    t_inf = jnp.where(has, t_inf, t_fea)
    m_inf_safe = jnp.where(has, m_inf, 1.0)
    m_fea_safe = jnp.where(has, m_fea, -1.0)
    if cfg.newton_iters > 0:
        t_ref, m_ref, n_ref = jax.vmap(
            lambda ti, tf, mi, mf: _refine(cfg, model, path, tr, ti, tf, mi, mf)
        )(t_inf, t_fea, m_inf_safe, m_fea_safe)
    else:  # grid only
        t_ref, m_ref, n_ref = t_fea, m_fea, jnp.zeros(sel.shape, jnp.int32)
    t_ref = jnp.where(has, t_ref, t_fea)
    m_ref = jnp.where(has, m_ref, m_fea)

    # 3. eq. 9 over every feasible candidate.
    cand_t = jnp.concatenate([t_ref, Tg, ts_prev[None]])
    cand_m = jnp.concatenate([m_ref, mg, m_prev[None]])
    cand_f = jnp.concatenate([has, fg, (m_prev <= 0.0)[None]])
    obj = jnp.where(cand_f, stop_objective(cand_t, ts_prev, cfg), jnp.inf)
    best = jnp.argmin(obj)
    any_f = jnp.any(cand_f)

    # 4. nothing feasible: the worst-case stop, flagged.
    ts = jnp.where(any_f, cand_t[best], cfg.t_wc)
    m = jnp.where(any_f, cand_m[best], mg[-1])
    iters = jnp.sum(jnp.where(has, n_ref, 0)).astype(jnp.int32)
    return StopTimeResult(
        ts=jnp.where(ok, ts, cfg.t_wc) * tr.scale,
        margin=jnp.where(ok, m, jnp.inf),
        feasible=ok & any_f,
        iters=jnp.where(ok, iters, 0),
    )


def _screen_samples(cfg: StopTimeConfig, tr: Transition) -> jax.Array:
    """(screen,) the samples a grid point is screened with: the peak of |γ̈|, where a
    too-short law first exceeds the limits (s = 1/3 for a stop from constant speed, the
    middle of a restart ramp), then two apart on either side, earlier first (on longer
    stops the speed terms move the active sample towards the start)."""
    K = cfg.samples
    peak = jnp.where(tr.restart, round((K - 1) / 2), round((K - 1) / 3))
    offsets = np.array([(-1) ** i * 2 * ((i + 1) // 2) for i in range(cfg.screen)])
    return jnp.clip(peak + offsets, 0, K - 1)


# The phases of the screened search's loop (:func:`_solve_screened`), in their order.
_SCREEN, _SEARCH, _NEIGHBOUR, _PREV, _NEWTON, _DONE = range(6)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class _Plan:
    """What the screened search of one lane holds fixed: grid (G,) its stop times (s, in
    the solver's units); xs, ks (S, K) the screen's (T, sample) pairs of each of its S
    passes; ts_prev () T_prev; tr, the lane's transition."""

    grid: jax.Array
    xs: jax.Array
    ks: jax.Array
    ts_prev: jax.Array
    tr: Transition

    @staticmethod
    def create(cfg: StopTimeConfig, tr: Transition, ts_prev) -> _Plan:
        """The screen's pairs: cfg.screen samples at every grid point below t_wc (and, in
        ``samples`` mode, sample 0 once: the law's start, the same for every T), padded
        to whole passes of K."""
        G, P, K = cfg.grid, cfg.screen, cfg.samples
        Tg = cfg.grid_points(ts_prev.dtype)
        # t_wc is not screened: the search reaches it only when no lower point is
        # feasible, and then its full margin is the one reported anyway.
        xs, ks = jnp.repeat(Tg[:-1], P), jnp.tile(_screen_samples(cfg, tr), G - 1)
        if cfg.mode == "samples":
            xs, ks = jnp.append(xs, Tg[0]), jnp.append(ks, 0)
        S = -(-xs.shape[0] // K)
        xs = jnp.pad(xs, (0, S * K - xs.shape[0]), constant_values=Tg[0]).reshape(S, K)
        ks = jnp.pad(ks, (0, S * K - ks.shape[0])).reshape(S, K)
        return _Plan(Tg, xs, ks, ts_prev, tr)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class _Search:
    """The screened search of one lane.

    phase: () int, the phase of the next pass; it: () int, passes so far.
    r: (S, K) the screen's torque ratios; open: (G,) bool, the grid points the screen
      has not proved infeasible.
    i: () int, the grid point the search tests next (G when none is left).
    found, j, m_j: whether a grid point is feasible, the first one and its margin.
    m_last: () the margin of the last infeasible point the search tested.
    m_a: () the margin of the bracket's infeasible end g_(j-1) (of t_wc when none is
      feasible). m_prev: () T_prev's margin (+inf when not needed).
    newton: the refinement of the bracket (g_(j-1), g_j].
    """

    phase: jax.Array
    it: jax.Array
    r: jax.Array
    open: jax.Array
    i: jax.Array
    found: jax.Array
    j: jax.Array
    m_j: jax.Array
    m_last: jax.Array
    m_a: jax.Array
    m_prev: jax.Array
    newton: _Newton

    @staticmethod
    def create(cfg: StopTimeConfig, plan: _Plan, ok) -> _Search:
        """The search before its first pass: screening where ``ok``, else done."""
        G = cfg.grid
        Tg = plan.grid
        inf = jnp.asarray(jnp.inf, Tg.dtype)
        z = jnp.zeros((), jnp.int32)
        return _Search(
            phase=jnp.where(ok, _SCREEN, _DONE).astype(jnp.int32),
            it=z,
            r=jnp.zeros(plan.xs.shape, Tg.dtype),
            open=jnp.ones(G, bool),
            i=jnp.asarray(G, jnp.int32),
            found=jnp.zeros((), bool),
            j=jnp.asarray(G - 1, jnp.int32),
            m_j=inf,
            m_last=inf,
            m_a=inf,
            m_prev=inf,
            newton=_Newton(Tg[-1], inf, Tg[-1], inf, Tg[-1], jnp.ones((), bool), z),
        )


def _open_points(cfg: StopTimeConfig, plan: _Plan, r) -> jax.Array:
    """(G,) bool: the grid points whose lower bound on the margin, from the screen's
    ratios r (S, K) and the reversal condition, is <= 0."""
    G, P = cfg.grid, cfg.screen
    n = (G - 1) * P
    lb = jnp.max(r.reshape(-1)[:n].reshape(G - 1, P), axis=1) - 1.0
    lb = jnp.maximum(jnp.append(lb, -1.0), _reversal(plan.tr, plan.grid * plan.tr.scale))
    if cfg.mode == "samples":
        lb = jnp.maximum(lb, r.reshape(-1)[n] - 1.0)
    return lb <= 0.0


def _next_open(open_, i) -> jax.Array:
    """() the first open grid point at or above i (G when none is)."""
    idx = jnp.arange(open_.shape[0], dtype=jnp.int32)
    return jnp.min(jnp.where(open_ & (idx >= i), idx, open_.shape[0]))


def _needs(cfg: StopTimeConfig, plan: _Plan, c: _Search) -> jax.Array:
    """(5,) bool: whether each phase after the screen still has work."""
    G = cfg.grid
    a = jnp.maximum(c.j - 1, 0)
    neighbour = jnp.where(c.found, (c.j > 0) & ~c.open[a], ~c.open[G - 1])
    prev = ~c.found | (plan.ts_prev < plan.grid[c.j])
    newton = c.found & (c.j > 0) & ~c.newton.done & (cfg.newton_iters > 0)
    return jnp.stack([c.i < G, neighbour, prev, newton, True])


def _advance(cfg: StopTimeConfig, plan: _Plan, c: _Search, after: int) -> _Search:
    """c moved to the first phase after ``after`` that has work; leaving a phase before
    Newton (re)starts it from the chord through the bracket's ends, which are final by
    the time Newton runs."""
    if after < _NEWTON:
        a = jnp.maximum(c.j - 1, 0)
        start = _newton_start(cfg, plan.grid[a], plan.grid[c.j], c.m_a, c.m_j)
        c = dataclasses.replace(c, newton=start)
    todo = _needs(cfg, plan, c) & (jnp.arange(_SEARCH, _DONE + 1) > after)
    return dataclasses.replace(c, phase=(_SEARCH + jnp.argmax(todo)).astype(jnp.int32))


def _screen(cfg: StopTimeConfig, plan: _Plan, c: _Search, r) -> _Search:
    """One screen pass, r (K,) the ratios of its (T, sample) pairs; after the last pass
    the search starts at the lowest open grid point."""
    S = plan.xs.shape[0]
    rs = c.r.at[jnp.minimum(c.it, S - 1)].set(r)
    open_ = _open_points(cfg, plan, rs)
    c = dataclasses.replace(c, it=c.it + 1, r=rs, open=open_, i=_next_open(open_, 0))
    return select(c.it < S, c, _advance(cfg, plan, c, _SCREEN))


def _search(cfg: StopTimeConfig, plan: _Plan, c: _Search, m) -> _Search:
    """Grid point c.i tested, m its margin: the first feasible one ends the search, an
    infeasible one moves it to the next open point."""
    feas = m <= 0.0
    c = dataclasses.replace(
        c,
        it=c.it + 1,
        i=jnp.where(feas, c.i, _next_open(c.open, c.i + 1)),
        found=c.found | feas,
        j=jnp.where(feas, c.i, c.j),
        m_j=jnp.where(feas, m, c.m_j),
        m_last=jnp.where(feas, c.m_last, m),
    )
    done = c.found | (c.i >= cfg.grid)
    # The search's last tested point is g_(j-1) (or t_wc) when it was open.
    c = dataclasses.replace(c, m_a=jnp.where(done, c.m_last, c.m_a))
    return select(done, _advance(cfg, plan, c, _SEARCH), c)


def _neighbour(cfg: StopTimeConfig, plan: _Plan, c: _Search, m) -> _Search:
    """m the margin of g_(j-1) (of t_wc when no grid point is feasible)."""
    c = dataclasses.replace(c, it=c.it + 1, m_a=m)
    return _advance(cfg, plan, c, _NEIGHBOUR)


def _prev(cfg: StopTimeConfig, plan: _Plan, c: _Search, m) -> _Search:
    """m the margin of T_prev."""
    c = dataclasses.replace(c, it=c.it + 1, m_prev=m)
    return _advance(cfg, plan, c, _PREV)


def _newton(cfg: StopTimeConfig, plan: _Plan, c: _Search, m) -> _Search:
    """One step (:func:`_newton_step`), m the margin at c.newton.t; done once converged or
    out of evaluations."""
    c = dataclasses.replace(c, it=c.it + 1, newton=_newton_step(cfg, c.newton, m))
    stay = ~c.newton.done & (c.newton.n < cfg.newton_iters)
    return select(stay, c, _advance(cfg, plan, c, _NEWTON))


def _point(cfg: StopTimeConfig, plan: _Plan, c: _Search):
    """What the next pass evaluates: (xb, kb) (K,) its (T, sample) pairs and x () the T
    whose reversal condition it takes (the screen's pairs, else K samples at the
    phase's point)."""
    G, K = cfg.grid, cfg.samples
    Tg = plan.grid
    a = jnp.maximum(c.j - 1, 0)
    x = jnp.select(
        [c.phase == _SEARCH, c.phase == _NEIGHBOUR, c.phase == _PREV, c.phase == _NEWTON],
        [Tg[jnp.minimum(c.i, G - 1)], jnp.where(c.found, Tg[a], Tg[-1]), plan.ts_prev,
         c.newton.t],
        Tg[-1],
    )
    screening = c.phase == _SCREEN
    s = jnp.minimum(c.it, plan.xs.shape[0] - 1)
    xb = jnp.where(screening, plan.xs[s], x)
    kb = jnp.where(screening, plan.ks[s], jnp.arange(K))
    return xb, kb, x


def _solve_screened(model, path, tr: Transition, ts_prev, cfg: StopTimeConfig, ok):
    """:func:`_solve` when one bracket is refined and eq. 9 increases with T (w1 < w0).

    Then the optimum over the reference path's candidates depends only on the first
    feasible grid point g_j, the full margins at g_(j-1), g_j and T_prev, and the refined
    bracket (g_(j-1), g_j]: every grid point above g_j has a larger objective, and the
    lowest sign change is that bracket. T_prev >= g_j cannot win either (its objective
    w0 T_prev exceeds g_j's by (w0 − w1)(T_prev − g_j)), so its margin is needed only
    below g_j or when no grid point is feasible.

    All of it is one ``while_loop`` whose every pass evaluates K (T, sample) ratios, one
    compiled copy of the torques for the whole solve, so a vmapped
    batch runs as many passes as its busiest lane needs (not the sum of each stage's
    slowest). Its phases, in order, each skipped where not needed:

    * :func:`_screen`: the screen's pairs (:meth:`_Plan.create`), K per pass (2 passes
      with the defaults); with the reversal condition, a lower bound on every grid
      point's margin: a positive one proves the point infeasible;
    * :func:`_search`: the unscreened points in full, in increasing T, until the first
      feasible;
    * :func:`_neighbour`: g_(j-1) in full, unless the search tested it (or t_wc when none
      is feasible, the margin then reported);
    * :func:`_prev`: T_prev in full (when needed, above);
    * :func:`_newton`: step 2 on (g_(j-1), g_j], as :func:`_refine`.

    The result (ts, margin, feasible) is the reference path's; ``iters`` counts only the
    bracket refined here.
    """
    plan = _Plan.create(cfg, tr, ts_prev)
    Tg = plan.grid

    def body(c: _Search) -> _Search:
        xb, kb, x = _point(cfg, plan, c)
        r = _map(cfg, lambda xk: _ratio_at(cfg, model, path, tr, xk[0] * tr.scale, xk[1]),
                 (xb, kb))
        m = jnp.maximum(jnp.max(r - 1.0), _reversal(tr, x * tr.scale))
        # Every phase's update is cheap next to the pass's torques, which all share; a
        # vmapped batch would compute every branch of a switch anyway.
        updates = (
            _screen(cfg, plan, c, r),
            _search(cfg, plan, c, m),
            _neighbour(cfg, plan, c, m),
            _prev(cfg, plan, c, m),
            _newton(cfg, plan, c, m),
        )
        out = c  # _DONE
        for phase, new in zip((_SCREEN, _SEARCH, _NEIGHBOUR, _PREV, _NEWTON), updates, strict=True):
            out = select(c.phase == phase, new, out)
        return out

    c = jax.lax.while_loop(lambda c: c.phase != _DONE, body, _Search.create(cfg, plan, ok))

    found = c.found & ok
    j = c.j
    has = found & (j > 0)
    t_fea = Tg[j]
    t_ref = jnp.where(has, c.newton.t_fea, t_fea)
    m_ref = jnp.where(has, c.newton.m_fea, c.m_j)
    # eq. 9 over the candidates, in the reference path's order (ties resolve alike).
    cand_t = jnp.stack([t_ref, t_fea, ts_prev])
    cand_m = jnp.stack([m_ref, c.m_j, c.m_prev])
    cand_f = jnp.stack([has, found, c.m_prev <= 0.0])
    obj = jnp.where(cand_f, stop_objective(cand_t, ts_prev, cfg), jnp.inf)
    best = jnp.argmin(obj)
    any_f = jnp.any(cand_f)
    ts = jnp.where(any_f, cand_t[best], cfg.t_wc)
    m = jnp.where(any_f, cand_m[best], c.m_a)
    return StopTimeResult(
        ts=jnp.where(ok, ts, cfg.t_wc) * tr.scale,
        margin=jnp.where(ok, m, jnp.inf),
        feasible=ok & any_f,
        iters=jnp.where(ok & has, c.newton.n, 0).astype(jnp.int32),
    )


_solve_jit = jax.jit(_solve)


def _solver(cfg: StopTimeConfig):
    """The jitted solve, or the plain one for a config with per-lane fields (tracers: no
    jit cache key), traced into the batch's program."""
    return _solve_jit if concrete_fields(cfg) else _solve


def stop_time(
    model, path: Path, state: TimingState, ts_prev, cfg: StopTimeConfig | None = None
) -> StopTimeResult:
    """The shortest robust stop time of eq. 9-10 from ``state`` (the timing at t*).

    model: ParamBox (Case 1, interval torques) or RobotModel (Case 2, nominal torques).
    ts_prev: the previous check's stop time (s), t_wc at the first check.
    Returns StopTimeResult(ts (s), margin m(ts), feasible, iters); ts is on the feasible
    side whenever ``feasible``; t_wc and feasible=False when no T in [t_min, t_wc] is.
    Single-sample; jit and vmap it to solve many states at once. Bad input: see the
    module docstring.
    """
    cfg = StopTimeConfig() if cfg is None else cfg
    _check_model(model)
    _raise_if_invalid("stop_time", path, state, ts_prev=ts_prev, cfg=cfg)
    return _solver(cfg)(model, path, stop_transition(state), ts_prev, cfg)


def restart_time(
    model, path: Path, gamma0, t_n, t_ramp_min, cfg: StopTimeConfig | None = None
) -> StopTimeResult:
    """The shortest torque-feasible restart ramp from rest at γ0 (``docs/design.md`` §4's restart
    law, γ̇ from 0 to 1 / t_n): ts (s) in [t_ramp_min, t_ramp_min t_wc / t_min], searched
    as :func:`stop_time` searches T (same grid, Newton and ``cfg.mode``) with eq. 9 reduced
    to the shortest ramp. feasible=False (ts the longest ramp) when none is: the robot
    cannot restart here under the model's torque limits. Single-sample, like stop_time.
    """
    cfg = StopTimeConfig() if cfg is None else cfg
    _check_model(model)
    tr = restart_transition(gamma0, t_n, t_ramp_min, cfg)
    _raise_if_invalid("restart_time", path, tr.state)
    if concrete(t_n, t_ramp_min):
        for name, v in (("t_n", t_n), ("t_ramp_min", t_ramp_min)):
            if not (np.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f"restart_time: {name} = {float(v)!r} s; need a finite value > 0")
    return transition_time(model, path, tr, cfg.t_min, cfg)


def transition_time(
    model, path: Path, tr: Transition, ts_prev, cfg: StopTimeConfig | None = None, active=True
) -> StopTimeResult:
    """:func:`stop_time` or :func:`restart_time` chosen per lane by ``tr.restart`` (one
    solve for a batch in which some runs move and others wait to restart). ts_prev is in
    the solver's units (the previous stop time for a stop; t_min for a restart, which
    makes eq. 9 the shortest ramp). No eager input checks: the lane is flagged
    infeasible instead. active: () bool; False marks a lane whose result is not needed
    (flagged infeasible, and it keeps no batched search looping)."""
    cfg = StopTimeConfig() if cfg is None else cfg
    _check_model(model)
    return _solver(cfg)(model, path, tr, ts_prev, cfg, active)
