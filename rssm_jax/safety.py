"""Speed and separation monitoring: safety-zone radii (paper eq. 2, 11) and the danger test.

Each robot link k is enclosed in a capsule of radius r_v around a segment [a_k, b_k]
between two points of the chain; its safety zone is the capsule of radius (eq. 2)

    r_SZ,k = r_v + S_r,k + S_s,k + S_h + ξ,

and a stop is engaged when d_kh < r_SZ,k + r_h for any zone k and human capsule h, with
d_kh the segment-segment distance (Ericson 2004) and r_h the human capsule's radius.

Zone points are named after :func:`rssm_jax.geometry.point_names`: ``base``, ``link{k}``
for the origin of joint frame k − 1 (0-based; MuJoCo body ``link{k}`` of
:func:`~rssm_jax.io.to_mjcf`, Craig's frame k of the modified DH table), ``flange`` and
``tool`` (the tool point). The Panda zones (:data:`PANDA_ZONES`, ``docs/design.md`` §6):

==== ======================= =========================================================
SZ1  ``link2`` → ``link4``   shoulder (joint frame 1, same origin as frame 0, z 0.333 m)
                             → elbow (joint frame 3, on joint 4's axis, 0.0825 m off
                             the upper-arm axis)
SZ2  ``link4`` → ``link5``   elbow → wrist (joint frame 4, on the forearm axis)
SZ3  ``link5`` → ``link7``   wrist → joint frame 6 (frame 5 shares the wrist origin)
SZ4  ``link7`` → ``tool``    joint frame 6 → the tool point (flange, 0.107 m, plus tool)
==== ======================= =========================================================

Terms (per zone k, distances in m, times in s):

* extreme points: a_e = a − r_v u, b_e = b + r_v u, u = (b − a)/|b − a| the zone's unit
  axis (u = 0 for a zero-length zone): the tips of the link capsule's spherical heads
  along its axis. Any point of the axis segment [a_e, b_e] is an affine combination of
  a_e and b_e, so (for a rigid segment) its velocity along a fixed direction lies
  between theirs: max(|ȧ_e·δ|, |ḃ_e·δ|) bounds how fast the zone approaches along δ.
* δ: the unit vector from the zone segment's closest point to the closest point of the
  nearest human capsule (least surface distance d_kh − r_h), the human held at its
  current pose. Where the segments touch (δ undefined) the full speed is used.
* v_k(q, q̇) = max(|ȧ_e·δ|, |ḃ_e·δ|) (eq. 11), or max(|ȧ_e|, |ḃ_e|) with
  ``project=False`` (direction-free, conservative); ȧ_e, ḃ_e by ``jax.jvp`` of the
  forward kinematics.
* S_r,k = ∫ v_k over the reaction time [t0, t* = t0 + t_r] along the current motion, by
  the trapezoid rule on its two ends: t_r (v_k(t0) + v_k(t*)) / 2, the state at t* being
  the stop trajectory's start.
* S_s,k = ∫_0^T v_k(q_s(τ), q̇_s(τ)) dτ along the stop (eq. 11), δ recomputed at every
  node from the predicted zone (δ(t) of the paper), by a fixed quadrature of
  ``quad_points`` nodes: Gauss-Legendre (default; the integrand is smooth but for the
  kinks of max and |·|) or the trapezoid rule.
* S_h = v_h (t_r + T): the human at the worst-case speed v_h during reaction and stop.

The stop trajectory is a callable τ ↦ (q, q̇) on [0, T] (jax-traceable) or a pair
(:class:`~rssm_jax.trajectory.Path`, :class:`~rssm_jax.trajectory.TimingState` at t*),
meaning the path-consistent stop of eq. 3-4 (``stop_timing`` and ``joint_state``).

Every function is single-sample, jit- and vmap-compatible.
"""

from __future__ import annotations

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax._util import concrete
from rssm_jax._util import static as _static
from rssm_jax.geometry import (
    Capsule,
    kinematic_points,
    pairwise_closest_points,
    point_names,
)
from rssm_jax.robot import RobotModel
from rssm_jax.trajectory import Path, TimingState, joint_state, stop_timing

__all__ = [
    "PANDA_ZONES",
    "QUADRATURES",
    "SafetyConfig",
    "ZoneTerms",
    "check_zones",
    "zone_segments",
    "zone_capsules",
    "extreme_points",
    "zone_speeds",
    "reaction_distance",
    "stopping_distance",
    "human_distance",
    "rest_radii",
    "zone_terms",
    "zone_radii",
    "clearance",
    "danger",
]

PANDA_ZONES = (("link2", "link4"), ("link4", "link5"), ("link5", "link7"), ("link7", "tool"))
QUADRATURES = ("gauss", "trapezoid")

_POINT = re.compile(r"^(base|flange|tool|link([1-9][0-9]*))$")
# Below this segment distance (m) the direction δ is taken as undefined.
_TOUCH = 1e-9


def _concrete(x):
    """x as a float when it is a concrete number or 0-d array, else None (a tracer, or a
    placeholder jax passes when it rebuilds the config)."""
    if not concrete(x) or isinstance(x, bool):
        return None
    if isinstance(x, int | float | np.number):
        return float(x)
    if isinstance(x, np.ndarray | jax.Array) and x.shape == ():
        return float(x)
    return None


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SafetyConfig:
    """Parameters of eq. 2 and the zones (defaults: ``docs/design.md`` §6, §8).

    Leaves (traceable, so a batch may vary them): t_r 0.005 s (reaction time, one
    200 Hz supervisor period), xi 0.01 m (perception and measurement errors ξ), r_v
    0.08 m (link radius; a float, or one per zone), v_h 1.6 m/s (worst-case human speed,
    ISO/TS 15066; it must be at least :func:`rssm_jax.human.speed_bound` of the simulated
    human for S_h to cover its motion).
    Static: zones, a tuple of (start, end) point names (module docstring; default
    :data:`PANDA_ZONES`); quad_points 16 (nodes of the S_s quadrature); quadrature
    ``"gauss"`` or ``"trapezoid"``; project True (v along δ as in eq. 11; False: full
    speeds).

    Raises ValueError naming the field for negative or non-finite numbers, malformed
    zone names, an r_v tuple of the wrong length, too few quadrature points or an unknown
    rule. Zones naming a frame the robot lacks are caught by :func:`check_zones` (also run
    by every function taking a robot).
    """

    t_r: float = 0.005
    xi: float = 0.01
    r_v: float | tuple[float, ...] = 0.08
    v_h: float = 1.6
    zones: tuple[tuple[str, str], ...] = _static(default=PANDA_ZONES)
    quad_points: int = _static(default=16)
    quadrature: str = _static(default="gauss")
    project: bool = _static(default=True)

    def __post_init__(self):
        zones = self.zones
        if not isinstance(zones, tuple | list) or len(zones) == 0:
            raise ValueError(f"SafetyConfig.zones = {zones!r}: need a non-empty tuple of pairs")
        zones = tuple(tuple(z) if isinstance(z, tuple | list) else z for z in zones)
        for k, z in enumerate(zones):
            if not (isinstance(z, tuple) and len(z) == 2 and all(isinstance(p, str) for p in z)):
                raise ValueError(
                    f"SafetyConfig.zones[{k}] = {z!r}: need a (start, end) pair of point names"
                )
            for p in z:
                if not _POINT.match(p):
                    raise ValueError(
                        f"SafetyConfig.zones[{k}] names the point {p!r}; points are 'base', "
                        "'link1'…'linkN' (joint-frame origins), 'flange' or 'tool'"
                    )
        object.__setattr__(self, "zones", zones)
        if isinstance(self.r_v, list):
            object.__setattr__(self, "r_v", tuple(self.r_v))
        # Leaves may be tracers or placeholders when jax rebuilds the config: check numbers.
        for name in ("t_r", "xi", "v_h"):
            v = _concrete(getattr(self, name))
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SafetyConfig.{name} = {v!r}: need a finite value >= 0")
        r_v = self.r_v
        if isinstance(r_v, tuple):
            if len(r_v) != len(zones):
                raise ValueError(
                    f"SafetyConfig.r_v has {len(r_v)} radii for {len(zones)} zones; "
                    "give one float or one per zone"
                )
            vals = r_v
        else:
            vals = (r_v,)
        for v in map(_concrete, vals):
            if v is not None and not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SafetyConfig.r_v = {r_v!r}: need finite radii >= 0 (m)")
        if self.quadrature not in QUADRATURES:
            raise ValueError(
                f"SafetyConfig.quadrature = {self.quadrature!r}: choose from {QUADRATURES}"
            )
        if not isinstance(self.quad_points, int) or self.quad_points < 2:
            raise ValueError(f"SafetyConfig.quad_points = {self.quad_points!r}: need an int >= 2")

    @property
    def n_zones(self) -> int:
        return len(self.zones)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ZoneTerms:
    """The terms of eq. 2 per zone: s_r, s_s (K,), s_h (), radius = r_SZ (K,), all m."""

    s_r: jax.Array
    s_s: jax.Array
    s_h: jax.Array
    radius: jax.Array


# --------------------------------------------------------------------------------------
# Zones
# --------------------------------------------------------------------------------------


def check_zones(robot: RobotModel, cfg: SafetyConfig) -> np.ndarray:
    """Row indices (K, 2) of the zones' points in :func:`~rssm_jax.geometry.kinematic_points`.

    Raises ValueError naming the zone and point when the robot lacks that frame.
    """
    names = point_names(robot.n)
    idx = []
    for k, zone in enumerate(cfg.zones):
        row = []
        for p in zone:
            if p not in names:
                raise ValueError(
                    f"SafetyConfig.zones[{k}] = {zone!r} names '{p}', but the {robot.n}-joint "
                    f"robot '{robot.name}' has the points {names[0]}, {names[1]}…{names[-3]}, "
                    f"{names[-2]}, {names[-1]}"
                )
            row.append(names.index(p))
        idx.append(row)
    return np.asarray(idx, dtype=np.int32)


def zone_segments(robot: RobotModel, cfg: SafetyConfig, q):
    """The zones' segments at joint angles ``q`` (n,) (rad): a, b (K, 3) (m, base frame)."""
    idx = check_zones(robot, cfg)
    pts = kinematic_points(robot, q)
    return pts[idx[:, 0]], pts[idx[:, 1]]


def _r_v(cfg: SafetyConfig, dtype):
    return jnp.broadcast_to(jnp.asarray(cfg.r_v, dtype=dtype), (cfg.n_zones,))


def zone_capsules(robot: RobotModel, cfg: SafetyConfig, q, radius=None) -> Capsule:
    """The zones as capsules (K,) at ``q``: radius r_v (the links), or ``radius`` (K,) or ()
    (e.g. the safety-zone radii r_SZ)."""
    a, b = zone_segments(robot, cfg, q)
    r = _r_v(cfg, a.dtype) if radius is None else jnp.asarray(radius, a.dtype)
    return Capsule(a, b, jnp.broadcast_to(r, (cfg.n_zones,)))


def extreme_points(a, b, r_v):
    """a_e = a − r_v u, b_e = b + r_v u with u the unit vector of b − a (0 if a = b).

    a, b: (K, 3) (m); r_v: (K,) or () (m). Returns a_e, b_e (K, 3): the points of each
    capsule farthest along its axis, the tips of its spherical heads.
    """
    d = b - a
    sq = jnp.sum(d * d, axis=-1, keepdims=True)
    pos = sq > 0
    inv = jnp.where(pos, jax.lax.rsqrt(jnp.where(pos, sq, 1.0)), 0.0)
    ru = jnp.asarray(r_v)[..., None] * d * inv
    return a - ru, b + ru


def _nearest_direction(a, b, human: Capsule):
    """δ (K, 3) toward the nearest human capsule (least surface distance) and whether it
    is defined (K,): False where the segments touch."""
    _, _, c1, c2, dist = pairwise_closest_points(a, b, human.a, human.b)  # (K, H)
    h = jnp.argmin(dist - human.radius[None, :], axis=1)
    pick = lambda x: jnp.take_along_axis(x, h[:, None], axis=1)[:, 0]
    d = pick(dist)
    ok = d > _TOUCH
    diff = jnp.take_along_axis(c2 - c1, h[:, None, None], axis=1)[:, 0]
    delta = diff / jnp.where(ok, d, 1.0)[:, None]
    return jnp.where(ok[:, None], delta, 0.0), ok


def zone_speeds(robot: RobotModel, cfg: SafetyConfig, q, qd, human: Capsule):
    """v_k (K,) (m/s) at the state (q, q̇) (rad, rad/s): the speed of eq. 11.

    max(|ȧ_e·δ|, |ḃ_e·δ|) with δ toward the nearest capsule of ``human`` (H,) (where the
    zone touches it, or with ``cfg.project = False``: max(|ȧ_e|, |ḃ_e|)).
    """
    idx = check_zones(robot, cfg)
    q = jnp.asarray(q)
    r_v = _r_v(cfg, q.dtype)

    def points(q):
        pts = kinematic_points(robot, q)
        a, b = pts[idx[:, 0]], pts[idx[:, 1]]
        return (a, b), extreme_points(a, b, r_v)

    ((a, b), _), (_, (va, vb)) = jax.jvp(points, (q,), (jnp.asarray(qd, q.dtype),))
    full = jnp.maximum(_norm(va), _norm(vb))
    if not cfg.project:
        return full
    delta, ok = _nearest_direction(a, b, human)
    along = jnp.maximum(jnp.abs(jnp.sum(va * delta, -1)), jnp.abs(jnp.sum(vb * delta, -1)))
    return jnp.where(ok, along, full)


def _norm(x):
    sq = jnp.sum(x * x, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


# --------------------------------------------------------------------------------------
# The terms of eq. 2
# --------------------------------------------------------------------------------------


def _stop_fn(stop, T):
    """The stop as a callable τ ↦ (q, q̇), and a T safe for the path law (T > 0)."""
    if isinstance(stop, tuple) and len(stop) == 2 and isinstance(stop[0], Path):
        path, state = stop
        if not isinstance(state, TimingState):
            raise TypeError("stop: expected (Path, TimingState at t*)")
        T_safe = jnp.where(T > 0, T, 1.0)  # stop_timing divides by T; S_s is 0 at T = 0

        def fn(tau):
            q, qd, _ = joint_state(path, stop_timing(state, T_safe, tau))
            return q, qd

        return fn
    if not callable(stop):
        raise TypeError(
            "stop: expected a callable tau -> (q, qd) or a (Path, TimingState) pair, got "
            f"{type(stop).__name__}"
        )
    return stop


def _nodes(cfg: SafetyConfig):
    """Quadrature nodes and weights on [0, 1] (numpy; static)."""
    K = cfg.quad_points
    if cfg.quadrature == "gauss":
        x, w = np.polynomial.legendre.leggauss(K)
        return 0.5 * (x + 1.0), 0.5 * w
    x = np.linspace(0.0, 1.0, K)
    w = np.full(K, 1.0 / (K - 1))
    w[[0, -1]] *= 0.5
    return x, w


def reaction_distance(robot: RobotModel, cfg: SafetyConfig, q, qd, human: Capsule, stop=None):
    """S_r (K,) (m): ∫ v_k over [t0, t0 + t_r] along the current motion.

    q, qd (n,): the state at t0 (rad, rad/s). With ``stop`` (see :func:`stopping_distance`;
    its start is the state at t*) the trapezoid rule t_r (v_k(t0) + v_k(t*)) / 2, else
    t_r v_k(t0).
    """
    v0 = zone_speeds(robot, cfg, q, qd, human)
    t_r = jnp.asarray(cfg.t_r, v0.dtype)
    if stop is None:
        return t_r * v0
    q1, qd1 = _stop_fn(stop, jnp.asarray(1.0, v0.dtype))(jnp.zeros((), v0.dtype))
    return 0.5 * t_r * (v0 + zone_speeds(robot, cfg, q1, qd1, human))


def stopping_distance(robot: RobotModel, cfg: SafetyConfig, T, stop, human: Capsule):
    """S_s (K,) (m) of eq. 11: ∫_0^T v_k(q_s(τ), q̇_s(τ)) dτ along the stop of duration T (s).

    stop: a callable τ ↦ (q, q̇) on [0, T], or (Path, TimingState at t*) for the
    path-consistent stop of eq. 3-4. Fixed quadrature (``cfg.quad_points`` nodes of
    ``cfg.quadrature``), human held at ``human`` (H,). 0 for T <= 0.
    """
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    fn = _stop_fn(stop, T)
    x, w = _nodes(cfg)
    taus = jnp.maximum(T, 0.0) * jnp.asarray(x, T.dtype)
    qs, qds = jax.vmap(fn)(taus)
    v = jax.vmap(lambda q, qd: zone_speeds(robot, cfg, q, qd, human))(qs, qds)  # (nodes, K)
    return jnp.maximum(T, 0.0) * jnp.sum(jnp.asarray(w, v.dtype)[:, None] * v, axis=0)


def human_distance(cfg: SafetyConfig, T):
    """S_h () (m) = v_h (t_r + T): the human's worst-case travel during reaction and stop."""
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    return cfg.v_h * (cfg.t_r + T)


def rest_radii(cfg: SafetyConfig, T=0.0):
    """r_SZ (K,) (m) of a robot at rest (S_r = S_s = 0): r_v + v_h (t_r + T) + ξ."""
    s_h = human_distance(cfg, T)
    return _r_v(cfg, s_h.dtype) + s_h + cfg.xi


def zone_terms(robot: RobotModel, cfg: SafetyConfig, q, qd, T, stop, human: Capsule):
    """All terms of eq. 2 (:class:`ZoneTerms`) for the check at t0.

    q, qd (n,): the state at t0 (rad, rad/s); T: the stop time (s); stop: the stop from t*
    (see :func:`stopping_distance`); human: the human capsules (H,) at t0. The same values
    as :func:`reaction_distance` (trapezoid form) and :func:`stopping_distance`, with the
    speeds at t0, t* and the quadrature nodes evaluated as one batch.
    """
    T = jnp.asarray(T, dtype=jnp.result_type(T, float))
    fn = _stop_fn(stop, T)
    x, w = _nodes(cfg)
    T_pos = jnp.maximum(T, 0.0)
    # τ = 0 is t*, the end of the reaction time; then the quadrature nodes of the stop.
    taus = T_pos * jnp.asarray(np.concatenate([[0.0], x]), T.dtype)
    qs, qds = jax.vmap(fn)(taus)
    q = jnp.asarray(q, qs.dtype)
    qs = jnp.concatenate([q[None], qs])
    qds = jnp.concatenate([jnp.asarray(qd, qs.dtype)[None], qds])
    v = jax.vmap(lambda q, qd: zone_speeds(robot, cfg, q, qd, human))(qs, qds)  # (2 + nodes, K)
    s_r = 0.5 * jnp.asarray(cfg.t_r, v.dtype) * (v[0] + v[1])
    s_s = T_pos * jnp.sum(jnp.asarray(w, v.dtype)[:, None] * v[2:], axis=0)
    s_h = human_distance(cfg, T)
    radius = _r_v(cfg, s_s.dtype) + s_r + s_s + s_h + cfg.xi
    return ZoneTerms(s_r, s_s, s_h, radius)


def zone_radii(robot: RobotModel, cfg: SafetyConfig, q, qd, T, stop, human: Capsule):
    """r_SZ (K,) (m) of eq. 2; arguments as :func:`zone_terms`."""
    return zone_terms(robot, cfg, q, qd, T, stop, human).radius


def clearance(robot: RobotModel, cfg: SafetyConfig, q, radii, human: Capsule):
    """d_kh − (r_k + r_h) (K, H) (m): zone k with radius ``radii`` (K,) or () against human
    capsule h, at ``q``; negative means the capsules overlap."""
    a, b = zone_segments(robot, cfg, q)
    dist = pairwise_closest_points(a, b, human.a, human.b)[-1]
    r = jnp.broadcast_to(jnp.asarray(radii, dist.dtype), (cfg.n_zones,))
    return dist - r[:, None] - human.radius[None, :]


def danger(robot: RobotModel, cfg: SafetyConfig, q, radii, human: Capsule):
    """True () when d_kh < r_SZ,k + r_h for any zone k and human capsule h (a stop)."""
    return jnp.any(clearance(robot, cfg, q, radii, human) < 0.0)
