"""Inverse dynamics: RNEA, the joint-torque regressor and interval RNEA (IA-RNEA).

Conventions (``docs/design.md`` §3): joint frames of :class:`~rssm_jax.robot.RobotModel`, revolute
joints about local z, gravity ``robot.gravity`` in the base frame, friction
``τ_f = fv q̇ + fc sign(q̇)`` (the Coulomb term is the set [-fc, fc] at q̇ = 0 in the
interval versions), and, where the robot has it, the rotor inertia ``armature q̈`` of
each joint (MuJoCo's ``armature``, Pinocchio's ``model.armature``).

The recursions are written once over "generic" operands: every kinematic and dynamic
quantity may be a real array or an :class:`~rssm_jax.interval.Interval`, so the same code
gives the point RNEA, IA-RNEA with interval parameters, and IA-RNEA with interval states
(q, q̇, q̈ boxes for continuous-time certificates).

IA-RNEA methods (Giusti & Nainer 2022 and two tighter forms):

``naive``
    Intervals on (m, c, I_c) propagated through the Newton-Euler recursion in its CoM
    form (the paper's IA-RNEA). O(N); widened by the dependency problem, since c enters
    several times.
``barycentric``
    The recursion in the barycentric parameters π = (m, m c, I_O) about each joint
    origin, in which the link wrench is linear: each link's own wrench is the exact hull,
    the outward recursion still wraps. O(N).
``regressor``
    τ = Y(q, q̇, q̈) π + τ_f with π_j = m_j (1, c_j, P(c_j)) + (0, 0, I_c,j): per link a
    mass times a quadratic in the CoM plus a linear term in the inertia, summed over
    independent links, so the hull over the original (m, c, I_c) box is the sum of
    per-term ranges (the quadratic enclosed by its centred form, exact to O(r²)). It is
    not Y π_mid ± |Y| π_rad over the π-box, because that box forgets that m, m c and I_O
    share m and c, and came out wider than ``naive`` on the wrist joints. Y has the closed
    form of Khalil & Dombre / Pinocchio's ``computeJointTorqueRegressor``: block
    (i, j ≥ i) = u_ijᵀ A_n,j + w_ijᵀ A_f,j with the link-j wrench maps A from its velocity
    and acceleration, u_ij = R_jᵀ z_i and w_ij = R_jᵀ (z_i × (o_j − o_i)). O(N²), trivial for N = 7.

All functions are single-sample, jit- and vmap-compatible.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rssm_jax import interval as iv
from rssm_jax.interval import Interval
from rssm_jax.robot import ParamBox, RobotModel, inertial_pi, payload_pi

__all__ = [
    "rnea",
    "ia_rnea",
    "regressor",
    "friction",
    "ia_friction",
    "METHODS",
    "kinematics",
    "pi_of",
    "unrolled",
]

METHODS = ("naive", "barycentric", "regressor")

_m = iv.mul


# Whether the link recursions are unrolled: None unrolls them on accelerators, where the
# unrolled chain fuses into a few kernels (a scan launches each step's kernels and writes
# its outputs to memory), and keeps the scan on XLA:CPU, which runs both alike and
# compiles the scan ~2x faster. True/False force it (benchmarks/solver.py --unroll).
UNROLL: bool | None = None


def unrolled() -> bool:
    """Whether the link recursions are unrolled (:data:`UNROLL`, or the backend's default)."""
    return jax.default_backend() != "cpu" if UNROLL is None else UNROLL


# Whether the regressor's vectors are kept per component (tuples of (n, n) arrays) or as
# arrays with a trailing axis: None splits them on accelerators, where XLA then fuses the
# (i, j) entries without stacking, slicing and concatenating (n, n, 3) arrays in memory,
# and stacks them on XLA:CPU, whose loops over broadcast components run slower than over
# the stacked axis. True/False force it (benchmarks/solver.py --split).
SPLIT: bool | None = None


def split_vectors() -> bool:
    """Whether the regressor works per component (:data:`SPLIT`, or the backend's default)."""
    return jax.default_backend() != "cpu" if SPLIT is None else SPLIT


def _rz_T(c, s, v):
    """Rz(q)ᵀ v for (..., 3) operands (cos/sin may be intervals)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return iv.stack([_m(c, x) + _m(s, y), _m(c, y) - _m(s, x), z], axis=-1)


def _rz(c, s, v):
    """Rz(q) v."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return iv.stack([_m(c, x) - _m(s, y), _m(s, x) + _m(c, y), z], axis=-1)


def _check_state(robot: RobotModel, q, qd, qdd):
    n = robot.n
    for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
        if x.shape != (n,):
            raise ValueError(
                f"{name}: expected shape ({n},) for the {n}-joint robot '{robot.name}', "
                f"got {tuple(x.shape)}; vmap over batches"
            )


def _state(x):
    return x if isinstance(x, Interval) else jnp.asarray(x, dtype=jnp.result_type(x, float))


def _like(x, promote: bool):
    """``x`` as an Interval when ``promote``: scan carries must keep one type."""
    return iv.as_interval(x) if promote else x


def _any_interval(*xs) -> bool:
    return any(isinstance(x, Interval) for x in jax.tree.leaves(xs, is_leaf=_is_iv))


def _is_iv(x) -> bool:
    return isinstance(x, Interval)


def kinematics(robot: RobotModel, q, qd, qdd):
    """Outward Newton-Euler recursion (Craig 2006, eqs. 6.45-6.47 for revolute joints).

    Returns ω, ω̇ and v̇ (the acceleration of each joint origin, gravity included as a
    base acceleration −g), each (n, 3) in the links' own frames, and (cos q, sin q).
    Any argument may be an :class:`Interval`; the recursion is a ``lax.scan`` over links.
    """
    c, s = iv.cos(q), iv.sin(q)
    promote = _any_interval(q, qd, qdd)

    def step(carry, x):
        w, wd, vd = carry
        rot, p, ci, si, qdi, qddi = x
        vd_parent = iv.cross(wd, p) + iv.cross(w, iv.cross(w, p)) + vd
        u = _rz_T(ci, si, iv.matvec(rot.T, w))
        ud = _rz_T(ci, si, iv.matvec(rot.T, wd))
        w = iv.stack([u[0], u[1], u[2] + qdi])
        # u × (q̇ z) = (u_y q̇, −u_x q̇, 0)
        wd = iv.stack([ud[0] + _m(u[1], qdi), ud[1] - _m(u[0], qdi), ud[2] + qddi])
        vd = _rz_T(ci, si, iv.matvec(rot.T, vd_parent))
        out = tuple(_like(v, promote) for v in (w, wd, vd))
        return out, out

    zero = jnp.zeros(3, robot.gravity.dtype)
    init = tuple(_like(v, promote) for v in (zero, zero, -robot.gravity))
    _, (ws, wds, vds) = jax.lax.scan(
        step, init, (robot.rot, robot.pos, c, s, qd, qdd), unroll=unrolled()
    )
    return ws, wds, vds, (c, s)


def _skew(v):
    """S(v) (..., 3, 3) with S(v) x = v × x."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = jnp.zeros(jnp.shape(v.lo if isinstance(v, Interval) else v)[:-1])
    return iv.stack(
        [iv.stack([o, -z, y], -1), iv.stack([z, o, -x], -1), iv.stack([-y, x, o], -1)], -2
    )


def _skew_sq(w):
    """S(w)² = w wᵀ − |w|² 1, with squares taken as squares (tight for intervals)."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    xx, yy, zz = iv.square(x), iv.square(y), iv.square(z)
    xy, xz, yz = _m(x, y), _m(x, z), _m(y, z)
    return iv.stack(
        [
            iv.stack([-(yy + zz), xy, xz], -1),
            iv.stack([xy, -(xx + zz), yz], -1),
            iv.stack([xz, yz, -(xx + yy)], -1),
        ],
        -2,
    )


def _lmat(w):
    """L(w) (..., 3, 6) with L(w) (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) = I w."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    o = jnp.zeros(jnp.shape(w.lo if isinstance(w, Interval) else w)[:-1])
    return iv.stack(
        [
            iv.stack([x, y, z, o, o, o], -1),
            iv.stack([o, x, o, y, z, o], -1),
            iv.stack([o, o, x, o, y, z], -1),
        ],
        -2,
    )


def _matmul(A, B):
    """A @ B for (..., m, k) @ (..., k, p), any mix of arrays and intervals."""
    if not isinstance(A, Interval) and not isinstance(B, Interval):
        return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)  # fuses, unlike dot
    Bt = B.swapaxes(-1, -2) if isinstance(B, Interval) else jnp.swapaxes(B, -1, -2)
    # (..., m, 1, k) * (..., 1, p, k) summed over k
    return iv.isum(_m(A[..., :, None, :], Bt[..., None, :, :]), axis=-1)


def _concat(xs, axis=-1):
    if not any(isinstance(x, Interval) for x in xs):
        return jnp.concatenate(xs, axis=axis)
    xs = [iv.as_interval(x) for x in xs]
    return Interval(
        jnp.concatenate([x.lo for x in xs], axis=axis),
        jnp.concatenate([x.hi for x in xs], axis=axis),
    )


def _wrench_maps(w, wd, vd):
    """A_f, A_n (..., 3, 10): link force and moment about its origin are A π (own frame).

    f = m v̇ + (S(ω̇) + S(ω)²) h,  n = (L(ω̇) + S(ω) L(ω)) I_O − S(v̇) h.
    """
    K = _skew(wd) + _skew_sq(w)
    LI = _lmat(wd) + _matmul(_skew(w), _lmat(w))
    batch = jnp.shape(w.lo if isinstance(w, Interval) else w)[:-1]
    A_f = _concat([vd[..., None], K, jnp.zeros((*batch, 3, 6))], axis=-1)
    A_n = _concat([jnp.zeros((*batch, 3, 1)), -_skew(vd), LI], axis=-1)
    return A_f, A_n


def friction(robot: RobotModel, qd):
    """fv q̇ + fc sign(q̇) (n,), sign(0) = 0."""
    return robot.fv * qd + robot.fc * jnp.sign(qd)


def ia_friction(fv: Interval, fc: Interval, qd):
    """Interval friction fv q̇ + fc sign(q̇); the Coulomb set is [-fc, fc] where q̇ may be 0."""
    if isinstance(qd, Interval):
        sgn = iv.sign(qd)
    else:
        sgn = iv.sign(Interval(qd, qd))
        sgn = Interval(jnp.where(qd == 0, -1.0, sgn.lo), jnp.where(qd == 0, 1.0, sgn.hi))
    return _m(fv, qd) + fc * sgn


def _backward(robot: RobotModel, cs, f_own, n_own):
    """Inward recursion (reverse ``lax.scan``): joint torques n_i · z from the links' own
    wrenches f_own, n_own (n, 3) about their origins in their own frames."""
    c, s = cs
    promote = _any_interval(f_own, n_own, c)
    # The child transform of link i is joint i+1's; the last link has none (zero wrench).
    rot_next = jnp.concatenate([robot.rot[1:], jnp.eye(3)[None]], 0)
    pos_next = jnp.concatenate([robot.pos[1:], jnp.zeros((1, 3))], 0)
    c_next = _concat([c[1:], jnp.ones(1)], 0)
    s_next = _concat([s[1:], jnp.zeros(1)], 0)

    def step(carry, x):
        f, nn = carry
        fo, no, rot, p, ci, si = x
        Rf = iv.matvec(rot, _rz(ci, si, f))
        Rn = iv.matvec(rot, _rz(ci, si, nn))
        nn = no + Rn + iv.cross(p, Rf)
        f = fo + Rf
        f, nn = _like(f, promote), _like(nn, promote)
        return (f, nn), nn[2]

    zero = _like(jnp.zeros(3), promote)
    _, taus = jax.lax.scan(
        step,
        (zero, zero),
        (f_own, n_own, rot_next, pos_next, c_next, s_next),
        reverse=True,
        unroll=unrolled(),
    )
    return taus


def pi_of(robot: RobotModel):
    """π (n, 10) of a point robot's links (m, m c, I about the joint origin), the payload
    merged rigidly into the last link."""
    pi = inertial_pi(robot.mass, robot.com, robot.inertia)
    cp = robot.flange_pos + robot.flange_rot @ robot.payload_com
    Ip = robot.flange_rot @ robot.payload_inertia @ robot.flange_rot.T
    return pi.at[-1].add(inertial_pi(robot.payload_mass, cp, Ip))


def _point_wrench(pi, w, wd, vd):
    """Link wrench (n, 3) about the origins for real π: f = m v̇ + ω̇×h + ω×(ω×h),
    n = I_O ω̇ + ω×(I_O ω) + h×v̇. The same as the wrench maps, without building them."""
    m, h = pi[..., 0:1], pi[..., 1:4]
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = (pi[..., k] for k in range(4, 10))

    def Iv(v):
        x, y, z = v[..., 0], v[..., 1], v[..., 2]
        return jnp.stack(
            [Ixx * x + Ixy * y + Ixz * z, Ixy * x + Iyy * y + Iyz * z, Ixz * x + Iyz * y + Izz * z],
            -1,
        )

    f = m * vd + jnp.cross(wd, h) + jnp.cross(w, jnp.cross(w, h))
    n = Iv(wd) + jnp.cross(w, Iv(w)) + jnp.cross(h, vd)
    return f, n


def _bary_tau(robot, pi, q, qd, qdd):
    ws, wds, vds, cs = kinematics(robot, q, qd, qdd)
    if not _any_interval(pi, ws, wds, vds):
        return _backward(robot, cs, *_point_wrench(pi, ws, wds, vds))
    # Interval π: the wrench maps A make each link's own wrench the exact hull.
    A_f, A_n = _wrench_maps(ws, wds, vds)  # (n, 3, 10)
    return _backward(robot, cs, iv.matvec(A_f, pi), iv.matvec(A_n, pi))


def rnea(robot: RobotModel, q, qd, qdd) -> jax.Array:
    """Joint torques (n,) N m of ``robot`` at state (q, q̇, q̈), each (n,): gravity,
    inertial and Coriolis terms by the Newton-Euler recursion, the rotor inertia and
    friction."""
    q, qd, qdd = (jnp.asarray(x, dtype=jnp.result_type(x, float)) for x in (q, qd, qdd))
    _check_state(robot, q, qd, qdd)
    tau = _bary_tau(robot, pi_of(robot), q, qd, qdd)
    if robot.armature is not None:
        tau = tau + robot.armature * qdd
    return tau + friction(robot, qd)


def _comps(x):
    """The components of a vector: a tuple as it is, an array's along its last axis."""
    return x if isinstance(x, tuple) else tuple(x[..., k] for k in range(x.shape[-1]))


def _pack(cs, like):
    """Components as a vector of the form of ``like`` (a tuple, or stacked last)."""
    return tuple(cs) if isinstance(like, tuple) else iv.stack(list(cs), -1)


def _at(x, idx):
    """``x[idx]`` over a vector's (or a matrix of rows') leading axes."""
    return tuple(_at(c, idx) for c in x) if isinstance(x, tuple) else x[idx]


def _each(f, *xs):
    """f applied per component of vectors of one form (to the whole (..., k) arrays when
    stacked)."""
    if isinstance(xs[0], tuple):
        return tuple(f(*cs) for cs in zip(*xs, strict=True))
    return f(*xs)


def _rsum(terms):
    """Σ terms, left to right."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _dot(a, b):
    """a · b of vectors of one form, (...) per entry; with intervals that of ``iv.dot``
    (the centre-radius form where one operand is real)."""
    if not isinstance(a, tuple):
        return iv.dot(a, b)
    if _any_interval(a, b):
        return iv.dot(iv.stack(list(a), -1), iv.stack(list(b), -1))
    return _rsum([x * y for x, y in zip(a, b, strict=True)])


def _real_sum(x):
    """Σ of a real vector's components, (...) per entry."""
    return _rsum(list(x)) if isinstance(x, tuple) else jnp.sum(x, -1)


def _cross(a, b):
    """a × b of 3-vectors of one form (tuples, or arrays (..., 3))."""
    (a0, a1, a2), (b0, b1, b2) = _comps(a), _comps(b)
    return _pack(
        [_m(a1, b2) - _m(a2, b1), _m(a2, b0) - _m(a0, b2), _m(a0, b1) - _m(a1, b0)], a
    )


def _matvec(M, x):
    """M x for M a tuple of row vectors (with tuple vectors) or a (..., 3, k) array."""
    if isinstance(x, tuple):
        return tuple(_dot_rows(row, x) for row in M)
    return iv.matvec(M, x)


def _dot_rows(row, x):
    """One row of :func:`_matvec`: the products summed, by ``iv.isum`` for intervals."""
    prods = [_m(a, b) for a, b in zip(row, x, strict=True)]
    return iv.isum(iv.stack(prods, -1), axis=-1) if _any_interval(prods) else _rsum(prods)


def _regressor_parts(robot: RobotModel, q, qd, qdd, split: bool):
    """The regressor's entries Y[i, j] (not masked) as vectors: y_m (n, n), y_h (3,) and
    y_I (6,), the coefficients of m, h = m c and I_O (Ixx, Ixy, Ixz, Iyy, Iyz, Izz);
    ``split`` gives them as tuples of (n, n) arrays, else as (n, n, 3) and (n, n, 6)."""
    ws, wds, vds, (c, s) = kinematics(robot, q, qd, qdd)
    promote = _any_interval(c)
    interval_states = _any_interval(q, qd, qdd)

    def frame(carry, x):
        R_prev, o_prev = carry
        rot, p, ci, si = x
        o = iv.matvec(R_prev, p) + o_prev
        rz = iv.stack(
            [iv.stack([ci, -si, 0.0]), iv.stack([si, ci, 0.0]), jnp.array([0.0, 0.0, 1.0])]
        )
        R = _matmul(_matmul(R_prev, rot), rz)
        out = (_like(R, promote), _like(o, promote))
        return out, out

    init = (_like(jnp.eye(3), promote), _like(jnp.zeros(3), promote))
    _, (Rw, ow) = jax.lax.scan(
        frame, init, (robot.rot, robot.pos, c, s), unroll=unrolled()
    )  # base frame
    RwT = Rw.swapaxes(-1, -2)  # (n, 3, 3): R_jᵀ
    if split:
        RwT = tuple(_comps(RwT[:, a]) for a in range(3))
        ws, wds, vds, z, ow = (_comps(x) for x in (ws, wds, vds, Rw[:, :, 2], ow))
    else:
        z = Rw[:, :, 2]
    # Axis 0 of an entry is i (the torque's joint), axis 1 is j (the link).
    RT = _at(RwT, (None,))
    z, o_i, o_j = _at(z, (slice(None), None)), _at(ow, (slice(None), None)), _at(ow, (None,))
    u = _matvec(RT, z)  # R_jᵀ z_i
    w = _matvec(RT, _cross(z, _each(lambda a, b: a - b, o_j, o_i)))  # R_jᵀ (z_i × (o_j − o_i))
    if split and interval_states:
        # Each entry's kernel would otherwise compute u and w again (for point states the
        # torque bound's kernel computes u, w and the entries once, fused).
        u, w = jax.lax.optimization_barrier((u, w))
    # Y_ij = u_ijᵀ A_n,j + w_ijᵀ A_f,j with the wrench maps of _wrench_maps written out
    # as cross products, so no (i, j, 10, 3) product is formed:
    #   m:   w·v̇,   h: v̇ × u + Kᵀ w = v̇ × u − ω̇ × w + ω × (ω × w),
    #   I_O: L(ω̇)ᵀ u − L(ω)ᵀ (ω × u).
    W, Wd, Vd = (_at(x, (None,)) for x in (ws, wds, vds))
    y_m = _dot(w, Vd)
    y_h = _each(
        lambda a, b, e: a - b + e,
        _cross(Vd, u), _cross(Wd, w), _cross(W, _cross(W, w)),
    )
    y_I = _each(lambda a, b: a - b, _lmat_T(Wd, u), _lmat_T(W, _cross(W, u)))
    if split and interval_states:
        # The torque bound's kernels would otherwise each compute the entries again.
        return jax.lax.optimization_barrier((y_m, y_h, y_I))
    return y_m, y_h, y_I


def regressor(robot: RobotModel, q, qd, qdd):
    """The joint-torque regressor Y (n, n, 10) with τ_rigid = Σ_j Y[:, j] π_j.

    π_j = (m, m c, I_O) of link j about its joint origin (see ``robot.inertial_pi``);
    Y[i, j] = 0 for j < i. States may be arrays or intervals (then Y is an Interval).
    """
    y_m, y_h, y_I = _regressor_parts(robot, q, qd, qdd, split_vectors())
    n = robot.n
    Y = iv.stack([y_m, *_comps(y_h), *_comps(y_I)], -1)  # (i, j, 10)
    mask = (jnp.arange(n)[:, None] <= jnp.arange(n)[None, :]).astype(float)[..., None]
    return Y * mask


def _lmat_T(v, u):
    """L(v)ᵀ u (6,): the coefficients of (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) in u · (I v)."""
    (vx, vy, vz), (ux, uy, uz) = _comps(v), _comps(u)
    return _pack(
        [
            _m(ux, vx),
            _m(ux, vy) + _m(uy, vx),
            _m(ux, vz) + _m(uz, vx),
            _m(uy, vy),
            _m(uy, vz) + _m(uz, vy),
            _m(uz, vz),
        ],
        v,
    )


def _naive_tau(box: ParamBox, q, qd, qdd):
    """The paper's IA-RNEA: intervals on m, c, I_c through the CoM-form recursion.

    Each link carries two bodies, itself and (on the last link only) the payload, whose
    mass interval is [0, 0] elsewhere; both enter in the CoM form F = m a_c,
    N = I_c ω̇ + ω × I_c ω + c × F.
    """
    robot = box.nominal
    ws, wds, vds, cs = kinematics(robot, q, qd, qdd)
    n = robot.n
    last = jnp.arange(n) == n - 1
    pm = Interval(
        jnp.where(last, box.payload_mass.lo, 0.0), jnp.where(last, box.payload_mass.hi, 0.0)
    )
    cp = jnp.where(last[:, None], robot.flange_pos + robot.flange_rot @ box.payload_com, 0.0)
    Ip = (pm * box.payload_gyration**2)[:, None, None] * jnp.eye(3)  # isotropic: no rotation
    f_own, n_own = None, None
    for m, c, I in ((box.mass, box.com, box.inertia), (pm, cp, Ip)):
        acc = vds + iv.cross(wds, c) + iv.cross(ws, iv.cross(ws, c))
        F = _m(m[:, None], acc)
        N = iv.matvec(I, wds) + iv.cross(ws, iv.matvec(I, ws)) + iv.cross(c, F)
        f_own = F if f_own is None else f_own + F
        n_own = N if n_own is None else n_own + N
    return _backward(robot, cs, f_own, n_own)


def _unit_pi_quadratic(y_I):
    """Q (3, 3) of φ(c) = Y0 + b·c + cᵀ Q c = Y · π(unit mass at c) from the I_O
    entries y_I (6,) of the regressor: a tuple of row tuples for a tuple y_I, else an
    (..., 3, 3) array."""
    Y4, Y5, Y6, Y7, Y8, Y9 = _comps(y_I)
    # I_O of a unit mass at c: Ixx = cy² + cz², Ixy = −cx cy, ... (the parallel-axis term)
    rows = [[Y7 + Y9, -0.5 * Y5, -0.5 * Y6], [-0.5 * Y5, Y4 + Y9, -0.5 * Y8],
            [-0.5 * Y6, -0.5 * Y8, Y4 + Y7]]
    if isinstance(y_I, tuple):
        return tuple(tuple(row) for row in rows)
    return iv.stack([iv.stack(row, -1) for row in rows], -2)


def _quad(Q, x):
    """xᵀ Q x per (i, j) for real Q (3, 3) and x (3,) per link j."""
    if isinstance(Q, tuple):
        return _rsum([Q[a][b] * x[a] * x[b] for a in range(3) for b in range(3)])
    return jnp.sum(Q * x[None, :, :, None] * x[None, :, None, :], axis=(-1, -2))


def _abs_rows(Q):
    """|Q| of a matrix of rows (tuples) or a (..., 3, 3) array."""
    if isinstance(Q, tuple):
        return tuple(tuple(iv.abs_max(x) for x in row) for row in Q)
    return iv.abs_max(Q)


def _regressor_entries(robot: RobotModel, q, qd, qdd):
    """The regressor as :func:`_regressor_tau` reads it: Y0 = Y_m (i, j), b = Y_h (3,),
    Y_I (6,) and Y[:, n − 1] (10,), every joint's entries of the last link. Per component
    where :func:`split_vectors`, else slices of the masked Y, as XLA:CPU runs them fastest
    (entries below the diagonal are not zero in the split form; the sums mask them)."""
    if not split_vectors():
        Y = regressor(robot, q, qd, qdd)
        return Y[..., 0], Y[..., 1:4], Y[..., 4:10], Y[:, robot.n - 1]
    y_m, y_h, y_I = _regressor_parts(robot, q, qd, qdd, True)
    last = (slice(None), robot.n - 1)
    return y_m, y_h, y_I, (y_m[last], *_at(y_h, last), *_at(y_I, last))


def _regressor_tau(box: ParamBox, q, qd, qdd):
    """Σ_j m_j φ_ij(c_j) + Y_I,ij · I_c,j over the original (m, c, I_c) box.

    With π_j = m_j (1, c_j, P(c_j)) + (0, 0, I_c,j), the torque is, per link, the product
    of the mass with a quadratic φ_ij of the CoM plus a linear term in the inertia about
    the CoM; links, masses, CoMs and inertias are independent, so the hull is the sum of
    per-term ranges. φ over the CoM box is enclosed by its centred form
    φ(c0) ± (|∇φ(c0)|·r + |Q| : r rᵀ), exact to O(r²) (r is 2.5 % of the CoM here).
    This is tighter than Y π_mid ± |Y| π_rad over the π-box, which forgets that m, m c
    and I_O share m and c.
    """
    robot = box.nominal
    n = robot.n
    Y0, b, y_I, y_last = _regressor_entries(robot, q, qd, qdd)
    Q = _unit_pi_quadratic(y_I)
    vec = _comps if isinstance(y_I, tuple) else (lambda x: x)
    c0, r = vec(box.com.mid), vec(box.com.rad)  # (n, 3) per link j, along the last axis
    Qc0 = _matvec(Q, c0)
    phi0 = Y0 + _dot(b, c0) + _dot(Qc0, c0)
    grad = _each(lambda x, y: x + 2.0 * y, b, Qc0)
    absQ = _abs_rows(Q)
    rad = _real_sum(_each(lambda g, x: iv.abs_max(g) * x, grad, r)) + _quad(absQ, r)
    if iv.rounding_enabled():
        eps = jnp.finfo(rad.dtype).eps
        abs_c0 = _each(jnp.abs, c0)
        mag = (
            iv.abs_max(Y0)
            + _real_sum(_each(lambda x, y: iv.abs_max(x) * y, b, abs_c0))
            + _quad(absQ, abs_c0)
        )
        # φ(c0) and the radius are float sums of ~20 terms when Y is real.
        rad = rad * (1 + 16 * eps) + 32 * eps * mag + jnp.finfo(rad.dtype).tiny
    I = box.inertia
    Ivec = _pack([I[:, 0, 0], I[:, 0, 1], I[:, 0, 2], I[:, 1, 1], I[:, 1, 2], I[:, 2, 2]], y_I)
    mask = (jnp.arange(n)[:, None] <= jnp.arange(n)[None, :]).astype(float)
    unit_payload = payload_pi(robot, jnp.asarray(1.0), box.payload_com, box.payload_gyration)
    up = vec(unit_payload)
    if isinstance(phi0, Interval):
        phi = Interval(iv.round_down(phi0.lo - rad), iv.round_up(phi0.hi + rad))
        mass_term = box.mass[None, :] * phi  # (i, j)
        inertia_term = _dot(y_I, Ivec)  # (i, j)
        tau = iv.isum((mass_term + inertia_term) * mask, axis=-1)
        return tau + box.payload_mass * _dot(y_last, up)
    # Real Y (point states): the whole sum in centre-radius form in plain floats, widened
    # once at the end by an a-priori bound on its rounding (no per-operation nextafter).
    # m φ ∈ m_c φ0 ± (|m_c| ρ + m_r (|φ0| + ρ)) for m = m_c ± m_r, φ = φ0 ± ρ.
    m_c, m_r = box.mass.mid[None, :], box.mass.rad[None, :]
    I_c, I_r = _each(lambda x: x.mid, Ivec), _each(lambda x: x.rad, Ivec)
    YI_c = _each(lambda y, i: y * i, y_I, I_c)
    mid_j = m_c * phi0 + _real_sum(YI_c)
    rad_j = (
        jnp.abs(m_c) * rad
        + m_r * (jnp.abs(phi0) + rad)
        + _real_sum(_each(lambda y, i: jnp.abs(y) * i, y_I, I_r))
    )
    if isinstance(y_I, tuple):
        # Every link sum is written out over (i, j) terms, the payload's column among
        # them, so that the bound has no other consumer of the entries to keep them in
        # memory for, and XLA fuses the entries into its kernel.
        last = (jnp.arange(n) == n - 1).astype(float)[None, :]
        yp_ij = _real_sum(_each(lambda y, p: y * p, (Y0, *b, *y_I), up)) * last
        link_sum = lambda x: _rsum([x[:, j] for j in range(n)])
        yp = link_sum(yp_ij)
    else:
        link_sum = lambda x: jnp.sum(x, -1)
        yp = _real_sum(_each(lambda y, p: y * p, y_last, up))
    p_c, p_r = box.payload_mass.mid, box.payload_mass.rad
    mid = link_sum(mid_j * mask) + p_c * yp
    radius = link_sum(rad_j * mask) + p_r * jnp.abs(yp)
    if iv.rounding_enabled():
        eps = jnp.finfo(mid.dtype).eps
        terms = n * 8 + 12  # float operations along the longest chain of each sum
        mag = (
            link_sum((jnp.abs(m_c * phi0) + _real_sum(_each(jnp.abs, YI_c))) * mask)
            + jnp.abs(p_c * yp)
            + radius
        )
        radius = radius + terms * eps * mag + n * jnp.finfo(mid.dtype).tiny
    return Interval(iv.round_down(mid - radius), iv.round_up(mid + radius))


def ia_rnea(box: ParamBox, q, qd, qdd, method: str = "regressor") -> Interval:
    """Interval joint torques (n,) enclosing ``rnea`` of every robot in ``box``.

    q, qd, qdd: (n,) arrays or Intervals (then every state in the boxes is covered).
    method: "naive" (the paper's IA-RNEA), "barycentric" or "regressor" (tightest; the
    hull over the (m, c, I_c) box to O(r²) in the CoM radius, for point states). The
    armature and friction over their boxes are included.
    """
    if method not in METHODS:
        raise ValueError(f"ia_rnea: method must be one of {METHODS}, got {method!r}")
    if not isinstance(box, ParamBox):
        raise TypeError(f"ia_rnea: box must be a ParamBox, got {type(box).__name__}")
    q, qd, qdd = _state(q), _state(qd), _state(qdd)
    robot = box.nominal
    _check_state(robot, q, qd, qdd)
    if method == "naive":
        tau = _naive_tau(box, q, qd, qdd)
    elif method == "barycentric":
        tau = _bary_tau(robot, box.pi, q, qd, qdd)
    else:
        tau = _regressor_tau(box, q, qd, qdd)
    tau = iv.as_interval(tau)
    if box.armature is not None:
        tau = tau + _m(box.armature, qdd)
    return tau + ia_friction(box.fv, box.fc, qd)
