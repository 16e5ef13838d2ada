"""Capsules (sphere-swept lines), segment-segment distance and forward kinematics.

A capsule (SSL, paper Sect. 2) is the set of points within ``radius`` of the segment
[a, b]; the surface distance of two capsules is the distance of their segments minus both
radii (negative when they overlap). Segment-segment closest points follow Ericson 2004,
*Real-Time Collision Detection*, §5.1.9, written without branches so that jit, vmap and
gradients see no NaN in any degenerate case (zero-length, parallel, crossing segments).

Forward kinematics uses the joint frames of :class:`~rssm_jax.robot.RobotModel`: joint
frame ``i`` (0-based) is frame ``i-1`` · (rot[i], pos[i]) · Rz(q_i), frame ``-1`` the base;
its origin is MuJoCo's ``xpos`` of body ``link{i+1}`` in :func:`~rssm_jax.io.to_mjcf`.
All positions are in the base frame, in metres.

Every function is single-sample; the geometric ones also broadcast over leading axes.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from rssm_jax.robot import RobotModel

__all__ = [
    "Capsule",
    "segment_closest_points",
    "segment_distance",
    "capsule_distance",
    "pairwise_closest_points",
    "pairwise_distance",
    "joint_frames",
    "flange_frame",
    "tool_point",
    "point_names",
    "kinematic_points",
    "point_velocity",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Capsule:
    """Sphere-swept lines: the points within ``radius`` of the segments [a, b].

    a, b: (..., 3) segment endpoints (m); radius: (...,) (m).
    """

    a: jax.Array
    b: jax.Array
    radius: jax.Array

    @property
    def shape(self) -> tuple[int, ...]:
        return self.radius.shape


def _dot(x, y):
    # A multiply-sum rather than a dot: fuses, and broadcasts over any leading axes.
    return jnp.sum(x * y, axis=-1)


def _cross(x, y):
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    return jnp.stack([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0], axis=-1)


def _safe_norm(x):
    """|x| over the last axis with a zero (not NaN) gradient at x = 0."""
    sq = _dot(x, x)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def segment_closest_points(p1, q1, p2, q2):
    """Closest points of the segments [p1, q1] and [p2, q2] (Ericson 2004, §5.1.9).

    Args: p1, q1, p2, q2: (..., 3) endpoints (m), broadcast together.
    Returns (s, t, c1, c2, dist): parameters s, t (...,) in [0, 1], the closest points
      c1 = p1 + s (q1 − p1) and c2 = p2 + t (q2 − p2) (..., 3), and dist = |c1 − c2|
      (...,) (m).

    Degenerate cases, all branch-free: a segment shorter than √eps times the other (or
    both of length ~0) is treated as a point; parallel segments (|sin θ| below ~16 eps)
    take s = 0 as Ericson does, then clamp, which still gives the minimum distance; for
    crossing segments dist = 0 and c1 = c2. Ericson's denominator a e − b² is computed as
    |d1 × d2|² and his numerator b f − c e as (d1 × d2)·(d2 × r) (Lagrange's identity):
    the same values without the cancellation that makes near-parallel pairs lose s.
    Divisions are guarded so that values and gradients stay finite everywhere; the
    gradient of dist is 0 where the segments touch.
    """
    p1, q1, p2, q2 = (jnp.asarray(x) for x in (p1, q1, p2, q2))
    dtype = jnp.result_type(p1, q1, p2, q2, float)
    eps = jnp.finfo(dtype).eps
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, b = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    c, f = _dot(d1, r), _dot(d2, r)
    # eps² (m²) is an absolute floor, so that a, e are never tiny denominators.
    pt1 = a <= eps * (a + e) + eps * eps
    pt2 = e <= eps * (a + e) + eps * eps
    a_s = jnp.where(pt1, 1.0, a)
    e_s = jnp.where(pt2, 1.0, e)
    n = _cross(d1, d2)
    nn = _dot(n, n)
    parallel = nn <= (16.0 * eps) ** 2 * a * e
    nn_s = jnp.where(parallel, 1.0, nn)
    # Both proper segments: closest points of the lines, s clamped, then t and again s.
    s_line = jnp.where(parallel, 0.0, jnp.clip(_dot(n, _cross(d2, r)) / nn_s, 0.0, 1.0))
    t_line = (b * s_line + f) / e_s
    s_t0 = jnp.clip(-c / a_s, 0.0, 1.0)  # s for t = 0 (also: segment 2 is a point)
    s_t1 = jnp.clip((b - c) / a_s, 0.0, 1.0)  # s for t = 1
    s_seg = jnp.where(t_line < 0.0, s_t0, jnp.where(t_line > 1.0, s_t1, s_line))
    t_seg = jnp.clip(t_line, 0.0, 1.0)
    t_pt1 = jnp.clip(f / e_s, 0.0, 1.0)  # segment 1 is a point
    s = jnp.where(pt1, 0.0, jnp.where(pt2, s_t0, s_seg))
    t = jnp.where(pt2, 0.0, jnp.where(pt1, t_pt1, t_seg))
    c1 = p1 + s[..., None] * d1
    c2 = p2 + t[..., None] * d2
    return s, t, c1, c2, _safe_norm(c1 - c2)


def segment_distance(p1, q1, p2, q2):
    """Distance (...,) (m) between the segments [p1, q1] and [p2, q2], each (..., 3)."""
    return segment_closest_points(p1, q1, p2, q2)[-1]


def capsule_distance(c1: Capsule, c2: Capsule):
    """Surface distance (...,) (m) of two capsules: segment distance − both radii.

    Negative when they overlap (bounded below by −(r1 + r2)). Broadcasts over the
    capsules' leading axes.
    """
    return segment_distance(c1.a, c1.b, c2.a, c2.b) - c1.radius - c2.radius


def pairwise_closest_points(p1, q1, p2, q2):
    """:func:`segment_closest_points` for every pair of K segments [p1, q1] (K, 3) and H
    segments [p2, q2] (H, 3): s, t, dist (K, H), c1, c2 (K, H, 3)."""
    return segment_closest_points(p1[:, None], q1[:, None], p2[None], q2[None])


def pairwise_distance(c1: Capsule, c2: Capsule):
    """Surface distances (K, H) (m) between K capsules ``c1`` and H capsules ``c2``
    (e.g. safety zones × human capsules)."""
    dist = pairwise_closest_points(c1.a, c1.b, c2.a, c2.b)[-1]
    return dist - c1.radius[:, None] - c2.radius[None, :]


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------


def _mm(A, B):
    # 3 × 3 products as multiply-sums: XLA fuses them, where tiny batched dots do not.
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def _mv(A, v):
    return jnp.sum(A * v[..., None, :], axis=-1)


def _times_rz(R, c, s):
    """R · Rz(q) from cos q, sin q."""
    x, y = R[..., :, 0], R[..., :, 1]
    return jnp.stack([c * x + s * y, c * y - s * x, R[..., :, 2]], axis=-1)


def _check_q(robot: RobotModel, q):
    q = jnp.asarray(q, dtype=jnp.result_type(q, robot.rot.dtype))
    if q.shape != (robot.n,):
        raise ValueError(
            f"q: expected shape ({robot.n},) for the {robot.n}-joint robot '{robot.name}', "
            f"got {tuple(q.shape)}; vmap over batches"
        )
    return q


def joint_frames(robot: RobotModel, q):
    """Base-frame poses of the joint frames at joint angles ``q`` (n,) (rad).

    Returns (R, o): R (n, 3, 3) the frame orientations, o (n, 3) their origins (m).
    Frame i = frame i-1 · (rot[i], pos[i]) · Rz(q_i); origin i is MuJoCo's ``xpos`` of
    body ``link{i+1}``. The chain is unrolled: n is small and the unrolled products fuse
    into one kernel on the GPU, where a scan would launch one per link.
    """
    q = _check_q(robot, q)
    c, s = jnp.cos(q), jnp.sin(q)
    R = jnp.eye(3, dtype=q.dtype)
    o = jnp.zeros(3, dtype=q.dtype)
    Rs, os = [], []
    for i in range(robot.n):
        o = o + _mv(R, robot.pos[i])
        R = _times_rz(_mm(R, robot.rot[i]), c[i], s[i])
        Rs.append(R)
        os.append(o)
    return jnp.stack(Rs), jnp.stack(os)


def _flange(robot: RobotModel, R, o):
    return _mm(R[-1], robot.flange_rot), o[-1] + _mv(R[-1], robot.flange_pos)


def flange_frame(robot: RobotModel, q):
    """The flange frame (R (3, 3), origin (3,) m) in the base frame at ``q`` (n,)."""
    R, o = joint_frames(robot, q)
    return _flange(robot, R, o)


def tool_point(robot: RobotModel, q):
    """The tool point (3,) (m) in the base frame at ``q`` (n,): flange · ``tool_pos``."""
    Rf, of = flange_frame(robot, q)
    return of + _mv(Rf, robot.tool_pos)


def point_names(n: int) -> tuple[str, ...]:
    """Names of the rows of :func:`kinematic_points` for an n-joint robot:
    ``base``, ``link1`` … ``link{n}`` (origin of joint frame 0 … n-1), ``flange``, ``tool``."""
    return ("base", *(f"link{k}" for k in range(1, n + 1)), "flange", "tool")


def kinematic_points(robot: RobotModel, q):
    """(n + 3, 3) base-frame points (m) at ``q``, in the order of :func:`point_names`:
    the base origin, the n joint-frame origins, the flange origin and the tool point."""
    R, o = joint_frames(robot, q)
    Rf, of = _flange(robot, R, o)
    tool = of + _mv(Rf, robot.tool_pos)
    return jnp.concatenate([jnp.zeros((1, 3), o.dtype), o, of[None], tool[None]], axis=0)


def point_velocity(fn, q, qd):
    """(fn(q), d/dt fn(q(t))) for joint velocity ``qd`` (rad/s), by one ``jax.jvp``.

    ``fn`` maps q (n,) to any pytree of points (e.g. :func:`tool_point` with the robot
    bound); the velocities have the points' shapes (m/s).
    """
    q = jnp.asarray(q)
    return jax.jvp(fn, (q,), (jnp.asarray(qd, dtype=q.dtype),))
