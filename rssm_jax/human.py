"""The simulated human (paper Sect. 4.1, ``docs/design.md`` §6): six capsules walking a line.

A kinematic tree in the spirit of Pereira & Althoff 2017: head, chest and two arms (upper
arm, forearm), each a capsule (:class:`~rssm_jax.geometry.Capsule`), rigid in a body frame
that walks back and forth on a straight line and turns by π at each end.

Frames (all in metres, seconds, radians):

* base frame: the robot's; the floor the human stands on is the plane z = ``floor_z``.
* path: the horizontal segment ``origin`` ± ``direction`` · ``path_length`` / 2 (x-y of
  the base frame); the default, origin (0.5, 0) and direction (0, 1), is parallel to the
  base y axis, 0.5 m in front of the base. The human faces along the walking direction;
  the body frame has x forward, y to the left, z up and its origin on the floor under the
  body axis. Body-frame heights are above the floor.

Motion law, one cycle of ``cycle_s`` = two half cycles, each:

1. walk the whole path (from origin − direction L/2 to origin + direction L/2 in the
   first half, back in the second)
   with a trapezoidal speed profile: acceleration ``accel`` up to ``speed``, cruise,
   deceleration ``accel`` to rest; this takes ``walk_s = path_length/speed + speed/accel``;
2. turn by +π about the vertical axis (heading from θ to θ + π, then to θ + 2π, θ the
   direction's angle from the base x axis)
   with the quintic smoothstep π p(u), p = 10u³ − 15u⁴ + 6u⁵, over ``turn_s``;
3. stand still for the rest of the half cycle.

Time is ``t + phase`` (s): each run has its own phase, any real (taken modulo the cycle);
at ``t + phase = 0`` the human stands at origin − direction L/2 facing ``direction``,
about to walk.

Default posture (body frame, left arm; the right arm is its mirror image y → −y): the head
segment on the body axis at 1.58-1.68 m (capsule r = 0.12: 1.46-1.80 m), the chest segment
at 1.05-1.30 m (r = 0.17: 0.88-1.47 m), shoulders at (0, ±0.20, 1.42), upper arms 0.30 m
hanging slightly forward and outward, forearms 0.30 m held forward, a little outward and
up, as when working at a bench (r = 0.06 for both). The hands reach 0.32 m sideways from
the body axis: whichever way the human walks, the arm on the robot's side reaches toward
it, and with the default floor 0.80 m below the robot base (a robot on a bench) chest and
arms pass at the heights the Panda works in. Walking the default path, the chest surface
comes within 0.33 m of the base axis and the near hand within ~0.12 m, so the human enters
the Panda's workspace (reach ~0.85 m) and induces stops, as in the paper.

Speed bound: during the walk every body point moves at the walking speed (≤ ``speed``),
during the turn (standing) at the angular rate times its distance from the body axis;
the two never overlap. :class:`HumanConfig` rejects a ``turn_s`` so short that any capsule
segment point would exceed ``speed``, so ``speed`` bounds the speed of every point of every
capsule segment at all times: it is the v_h of S_h = v_h (t_r + T) (:func:`speed_bound`).

A parked human (``speed = 0``) stands still at ``origin`` facing ``direction``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax._util import concrete
from rssm_jax._util import static as _static
from rssm_jax.geometry import Capsule
from rssm_jax.trajectory import P1_MAX

__all__ = [
    "HumanConfig",
    "HumanPose",
    "CAPSULE_NAMES",
    "human_pose",
    "human_capsules",
    "body_segments",
    "speed_bound",
]

CAPSULE_NAMES = (
    "head",
    "chest",
    "upper_arm_left",
    "upper_arm_right",
    "forearm_left",
    "forearm_right",
)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class HumanConfig:
    """The human's motion and body; every field static (hashable, validated once), and
    each may be a batch's per-lane value (:meth:`rssm_jax.simulate.SimConfig.at_lane`).

    Motion (defaults): speed 1.6 m/s (ISO/TS 15066 walking speed, paper Sect. 4.1; 0
    parks the human), accel 2.0 m/s² (not in the paper: a brisk walking start/stop; the
    speed is then reached after 0.8 s and 0.64 m, leaving 0.72 m of cruise on the 2 m
    path), path_length 2.0 m, origin (0.50, 0.0) m (the path's midpoint, base frame x-y),
    direction (0.0, 1.0) (its walking direction, normalised here), cycle_s 10.0 s (one
    back-and-forth cycle),
    turn_s 2.0 s (each π turn; the slowest that fits: walk 2.05 s + turn 2.0 s of each
    5 s half cycle, and the hands then stay below 1.6 m/s while turning), floor_z −0.80 m.

    Body (defaults, see the module docstring): head_radius 0.12, chest_radius 0.17,
    arm_radius 0.06 m (``docs/design.md`` §8); head_z (1.58, 1.68) and chest_z (1.05, 1.30) m, the
    segment endpoints on the body axis above the floor; shoulder (0.0, 0.20, 1.42) m, the
    left shoulder in the body frame; upper_arm_length 0.30, forearm_length 0.30 m;
    upper_arm_dir (0.1, 0.25, −1.0), forearm_dir (1.0, 0.15, 0.15), the left arm's
    directions in the body frame (normalised here).

    Validation only: base_radius 0.10 m and base_height 0.333 m describe the robot base
    as a vertical cylinder from the floor to its first joint (the Panda's shoulder
    height by default); a path or any capsule, at any time of the cycle, inside it
    raises a ValueError.

    Raises ValueError naming the field for negative or non-finite values, an ``accel``
    too low to reach ``speed`` on the path, a ``cycle_s`` shorter than two walks and two
    turns, a ``turn_s`` too fast for the speed bound, and a path or capsule inside the base.
    """

    speed: float = _static(default=1.6)
    accel: float = _static(default=2.0)
    path_length: float = _static(default=2.0)
    origin: tuple[float, float] = _static(default=(0.50, 0.0))
    direction: tuple[float, float] = _static(default=(0.0, 1.0))
    cycle_s: float = _static(default=10.0)
    turn_s: float = _static(default=2.0)
    floor_z: float = _static(default=-0.80)
    head_radius: float = _static(default=0.12)
    chest_radius: float = _static(default=0.17)
    arm_radius: float = _static(default=0.06)
    head_z: tuple[float, float] = _static(default=(1.58, 1.68))
    chest_z: tuple[float, float] = _static(default=(1.05, 1.30))
    shoulder: tuple[float, float, float] = _static(default=(0.0, 0.20, 1.42))
    upper_arm_length: float = _static(default=0.30)
    forearm_length: float = _static(default=0.30)
    upper_arm_dir: tuple[float, float, float] = _static(default=(0.1, 0.25, -1.0))
    forearm_dir: tuple[float, float, float] = _static(default=(1.0, 0.15, 0.15))
    base_radius: float = _static(default=0.10)
    base_height: float = _static(default=0.333)

    def __post_init__(self):
        # Canonical floats and tuples: hashable, so jit can key on the config and the
        # validation below runs once per distinct config (unflattening re-runs __init__).
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            try:
                if isinstance(f.default, tuple):
                    v = tuple(float(x) for x in np.ravel(np.asarray(v, dtype=float)))
                else:
                    v = float(v)
            except (TypeError, ValueError):
                _fail(
                    f.name,
                    v,
                    "must be a number"
                    if not isinstance(f.default, tuple)
                    else "must be a sequence of numbers",
                )
            object.__setattr__(self, f.name, v)
        if len(self.direction) == 2 and np.hypot(*self.direction) > 0:
            d = np.asarray(self.direction) / np.hypot(*self.direction)
            object.__setattr__(self, "direction", (float(d[0]), float(d[1])))
        _validate(self)

    @property
    def walk_s(self) -> float:
        """Duration (s) of one walk along the path (trapezoidal profile)."""
        if _parked(self):
            return 0.0
        return self.path_length / self.speed + self.speed / self.accel


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class HumanPose:
    """The body frame at one time: position (3,) (m, base frame; on the floor), heading ()
    (rad, of the body x axis from the base x axis), velocity (3,) (m/s), heading_rate ()
    (rad/s)."""

    position: jax.Array
    heading: jax.Array
    velocity: jax.Array
    heading_rate: jax.Array


def _smooth(u):
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _smooth_d(u):
    v = u * (1.0 - u)
    return 30.0 * v * v


def _parked(cfg: HumanConfig) -> bool:
    """Whether the human stands still: speed 0 (a per-lane speed, a tracer, is a walking
    one: a batch keeps parked and walking humans apart)."""
    return concrete(cfg.speed) and cfg.speed == 0.0


def _xp(cfg: HumanConfig, fields: tuple[str, ...]):
    """numpy where the ``fields`` of ``cfg`` are numbers, jax.numpy where one is a
    per-lane value (a tracer)."""
    return np if concrete(*(getattr(cfg, f) for f in fields)) else jnp


_BODY = ("shoulder", "upper_arm_dir", "forearm_dir", "upper_arm_length", "forearm_length",
         "head_z", "chest_z")
_RADII = ("head_radius", "chest_radius", "arm_radius")


def _pose(cfg: HumanConfig, t, xp):
    """Body-frame pose at time(s) ``t`` (any shape) with numpy or jax.numpy as ``xp``."""
    t = xp.asarray(t, dtype=float)
    zero = 0.0 * t
    (ox, oy), (dx, dy) = cfg.origin, cfg.direction
    theta = math.atan2(dy, dx) if concrete(dx, dy) else jnp.arctan2(dy, dx)
    if _parked(cfg):  # static branch
        pos = xp.stack([zero + ox, zero + oy, zero + cfg.floor_z], -1)
        return pos, zero + theta, xp.stack([zero, zero, zero], -1), zero
    v, a, L = cfg.speed, cfg.accel, cfg.path_length
    half = 0.5 * cfg.cycle_s
    ta, tw = v / a, cfg.walk_s
    tc = xp.mod(t, cfg.cycle_s)
    back = tc >= half  # second half cycle: walking toward −y
    u = tc - xp.where(back, half, 0.0)
    ud = tw - u
    s = xp.where(
        u < ta,
        0.5 * a * u * u,
        xp.where(
            u < tw - ta,
            0.5 * v * ta + v * (u - ta),
            xp.where(u < tw, L - 0.5 * a * ud * ud, L),
        ),
    )
    sp = xp.where(u < ta, a * u, xp.where(u < tw - ta, v, xp.where(u < tw, a * ud, 0.0)))
    sign = xp.where(back, -1.0, 1.0)
    w = xp.clip((u - tw) / cfg.turn_s, 0.0, 1.0)
    heading = theta + xp.where(back, np.pi, 0.0) + np.pi * _smooth(w)
    rate = (np.pi / cfg.turn_s) * _smooth_d(w)
    along = sign * (s - 0.5 * L)
    pos = xp.stack([ox + dx * along, oy + dy * along, zero + cfg.floor_z], -1)
    vel = xp.stack([dx * (sign * sp), dy * (sign * sp), zero], -1)
    return pos, heading, vel, rate


def body_segments(cfg: HumanConfig) -> np.ndarray:
    """(6, 2, 3) capsule segment endpoints in the body frame (m), order CAPSULE_NAMES
    (numpy; jax.numpy for a config with per-lane fields)."""
    xp = _xp(cfg, _BODY)
    sh_l = xp.asarray(cfg.shoulder)
    mirror = np.array([1.0, -1.0, 1.0])
    du = xp.asarray(cfg.upper_arm_dir) / xp.linalg.norm(xp.asarray(cfg.upper_arm_dir))
    df = xp.asarray(cfg.forearm_dir) / xp.linalg.norm(xp.asarray(cfg.forearm_dir))
    el_l = sh_l + cfg.upper_arm_length * du
    hand_l = el_l + cfg.forearm_length * df
    axis = lambda z: xp.array([0.0, 0.0, z])
    return xp.array(
        [
            [axis(cfg.head_z[0]), axis(cfg.head_z[1])],
            [axis(cfg.chest_z[0]), axis(cfg.chest_z[1])],
            [sh_l, el_l],
            [sh_l * mirror, el_l * mirror],
            [el_l, hand_l],
            [el_l * mirror, hand_l * mirror],
        ]
    )


def _radii(cfg: HumanConfig) -> np.ndarray:
    return _xp(cfg, _RADII).array([cfg.head_radius, cfg.chest_radius] + [cfg.arm_radius] * 4)


def _world(P, pos, heading, xp):
    """Body points P (6, 2, 3) placed at pos (..., 3) with heading (...): (..., 6, 2, 3)."""
    c = xp.cos(heading)[..., None, None]
    s = xp.sin(heading)[..., None, None]
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    p = pos[..., None, None, :]
    return xp.stack([p[..., 0] + c * x - s * y, p[..., 1] + s * x + c * y, p[..., 2] + z], -1)


def human_pose(cfg: HumanConfig, t, phase=0.0) -> HumanPose:
    """The body frame at time ``t`` (s) of a run with ``phase`` (s); see the module
    docstring for the motion law. Scalars in, :class:`HumanPose` out."""
    pos, heading, vel, rate = _pose(cfg, jnp.asarray(t) + phase, jnp)
    return HumanPose(pos, heading, vel, rate)


def human_capsules(cfg: HumanConfig, t, phase=0.0) -> Capsule:
    """The six capsules (order CAPSULE_NAMES) at time ``t`` (s) of a run with ``phase``
    (s): a, b (6, 3) in the base frame (m), radius (6,) (m)."""
    pos, heading, _, _ = _pose(cfg, jnp.asarray(t) + phase, jnp)
    P = jnp.asarray(body_segments(cfg), dtype=pos.dtype)
    seg = _world(P, pos, heading, jnp)
    return Capsule(seg[:, 0], seg[:, 1], jnp.asarray(_radii(cfg), dtype=pos.dtype))


def speed_bound(cfg: HumanConfig) -> float:
    """An upper bound (m/s) on the speed of every point of every capsule segment, at all
    times: ``cfg.speed`` (validation guarantees the turns stay below it); 0 if parked."""
    return cfg.speed


def _turn_speed(cfg: HumanConfig) -> float:
    """Peak speed (m/s) of a capsule segment point during a turn: the peak angular rate
    times the largest horizontal distance from the body axis, reached at an endpoint."""
    P = body_segments(cfg)
    r = float(np.max(np.hypot(P[..., 0], P[..., 1])))
    return np.pi * P1_MAX / cfg.turn_s * r


def _fail(field, value, why):
    raise ValueError(f"HumanConfig.{field} = {value!r}: {why}")


@functools.lru_cache(maxsize=256)
def _validate(cfg: HumanConfig) -> None:
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if not np.all(np.isfinite(v)):
            _fail(f.name, v, "must be finite")
    nonneg = (
        "speed",
        "path_length",
        "head_radius",
        "chest_radius",
        "arm_radius",
        "upper_arm_length",
        "forearm_length",
        "base_radius",
    )
    for name in nonneg:
        if getattr(cfg, name) < 0:
            _fail(name, getattr(cfg, name), "must be >= 0")
    for name in ("accel", "cycle_s", "turn_s"):
        if getattr(cfg, name) <= 0:
            _fail(name, getattr(cfg, name), "must be > 0")
    for name, n in (("head_z", 2), ("chest_z", 2), ("shoulder", 3), ("origin", 2)):
        if len(getattr(cfg, name)) != n:
            _fail(name, getattr(cfg, name), f"need {n} numbers")
    for name in ("upper_arm_dir", "forearm_dir"):
        d = getattr(cfg, name)
        if len(d) != 3 or np.linalg.norm(d) == 0:
            _fail(name, d, "need a non-zero 3-vector (body frame: x forward, y left, z up)")
    if len(cfg.direction) != 2 or np.hypot(*cfg.direction) == 0:
        _fail("direction", cfg.direction, "need a non-zero 2-vector (base frame x-y)")
    for name in ("head_z", "chest_z"):
        lo, hi = getattr(cfg, name)
        if lo > hi:
            _fail(name, getattr(cfg, name), "need (lower, upper) heights above the floor")
    if _path_distance(cfg) <= cfg.base_radius:
        _fail(
            "origin",
            cfg.origin,
            f"the human's path runs through the robot base (a cylinder of radius "
            f"{cfg.base_radius} m: robot.base_radius)",
        )
    if cfg.speed > 0:
        if cfg.speed**2 / cfg.accel > cfg.path_length:
            _fail(
                "accel",
                cfg.accel,
                f"too low to reach speed = {cfg.speed} m/s on path_length = "
                f"{cfg.path_length} m; need accel >= speed² / path_length = "
                f"{cfg.speed**2 / cfg.path_length:.4g} m/s²",
            )
        need = 2.0 * (cfg.walk_s + cfg.turn_s)
        if cfg.cycle_s < need:
            _fail(
                "cycle_s",
                cfg.cycle_s,
                f"shorter than two walks ({cfg.walk_s:.4g} s each) and two turns "
                f"(turn_s = {cfg.turn_s} s): need >= {need:.4g} s",
            )
        vt = _turn_speed(cfg)
        if vt > cfg.speed * (1.0 + 1e-12):
            _fail(
                "turn_s",
                cfg.turn_s,
                f"too fast: the hands would move at {vt:.4g} m/s while turning, above "
                f"speed = {cfg.speed} m/s, the bound S_h relies on; need turn_s >= "
                f"{cfg.turn_s * vt / cfg.speed:.4g} s",
            )
    _check_base(cfg)


def _path_distance(cfg: HumanConfig) -> float:
    """Distance (m) in x-y from the base axis to the path segment."""
    o, d = np.asarray(cfg.origin), np.asarray(cfg.direction)
    half = 0.5 * cfg.path_length if cfg.speed > 0 else 0.0
    u = np.clip(-np.dot(o, d), -half, half)
    return float(np.hypot(*(o + u * d)))


def _check_base(cfg: HumanConfig) -> None:
    """Rejects a capsule entering the base cylinder at any time of the cycle (sampled every
    ~5 ms and at 33 points per segment: a check on the config, not a certificate)."""
    times = np.linspace(0.0, cfg.cycle_s, 2001)
    pos, heading, _, _ = _pose(cfg, times, np)
    seg = _world(body_segments(cfg), pos, heading, np)  # (T, 6, 2, 3)
    u = np.linspace(0.0, 1.0, 33)[:, None]
    pts = seg[..., :1, :] + u * (seg[..., 1:, :] - seg[..., :1, :])  # (T, 6, 33, 3)
    rho = np.hypot(pts[..., 0], pts[..., 1])
    dz = np.maximum(0.0, np.maximum(pts[..., 2] - cfg.base_height, cfg.floor_z - pts[..., 2]))
    gap = np.hypot(np.maximum(rho - cfg.base_radius, 0.0), dz).min(axis=-1) - _radii(cfg)
    if np.any(gap < 0):
        ti, k = np.unravel_index(np.argmin(gap), gap.shape)
        raise ValueError(
            f"HumanConfig: the {CAPSULE_NAMES[k]} capsule enters the robot base (a cylinder "
            f"of radius {cfg.base_radius} m, robot.base_radius, up to its first joint at "
            f"{cfg.base_height} m) "
            f"at t = {times[ti]:.3f} s of the cycle; move the path out (origin = "
            f"{cfg.origin} m) or change the posture (shoulder, upper_arm_dir, forearm_dir, "
            "upper_arm_length, forearm_length, radii)"
        )
