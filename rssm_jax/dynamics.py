"""Inverse dynamics: RNEA, the joint-torque regressor and interval RNEA (IA-RNEA).

Conventions (DESIGN.md §3): joint frames of :class:`~rssm_jax.robot.RobotModel`, revolute
joints about local z, gravity ``robot.gravity`` in the base frame, friction
``τ_f = fv q̇ + fc sign(q̇)`` (the Coulomb term is the set [-fc, fc] at q̇ = 0 in the
interval versions).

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
    per-term ranges (the quadratic enclosed by its centred form, exact to O(r²)). This
    departs from DESIGN.md §3, which takes Y π_mid ± |Y| π_rad over the π-box: that hull
    forgets that m, m c and I_O share m and c and was wider than ``naive`` on the wrist
    joints. Y has the closed form of Khalil & Dombre / Pinocchio's
    ``computeJointTorqueRegressor``: block (i, j ≥ i) = u_ijᵀ A_n,j + w_ijᵀ A_f,j with the
    link-j wrench maps A from its velocity and acceleration, u_ij = R_jᵀ z_i and
    w_ij = R_jᵀ (z_i × (o_j − o_i)). O(N²), trivial for N = 7.

All functions are single-sample, jit- and vmap-compatible.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from rssm_jax import interval as iv
from rssm_jax.interval import Interval
from rssm_jax.robot import ParamBox, RobotModel, inertial_pi

__all__ = ["rnea", "ia_rnea", "regressor", "friction", "ia_friction", "METHODS", "kinematics"]

METHODS = ("naive", "barycentric", "regressor")

_m = iv._mul


def _zero_like(x):
    return jnp.zeros(x.shape, x.dtype) if not isinstance(x, Interval) else jnp.zeros(x.shape)


def _rz_T(c, s, v):
    """Rz(q)ᵀ v for a (3,) operand (cos/sin may be intervals)."""
    return iv.stack([_m(c, v[0]) + _m(s, v[1]), _m(c, v[1]) - _m(s, v[0]), v[2]])


def _rz(c, s, v):
    """Rz(q) v."""
    return iv.stack([_m(c, v[0]) - _m(s, v[1]), _m(s, v[0]) + _m(c, v[1]), v[2]])


def _to_child(robot: RobotModel, i: int, c, s, v):
    """R_iᵀ v = Rz(q_i)ᵀ rot_iᵀ v: a vector of frame i-1 in frame i."""
    return _rz_T(c[i], s[i], iv.matvec(robot.rot[i].T, v))


def _to_parent(robot: RobotModel, i: int, c, s, v):
    """R_i v = rot_i Rz(q_i) v: a vector of frame i in frame i-1."""
    return iv.matvec(robot.rot[i], _rz(c[i], s[i], v))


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


def kinematics(robot: RobotModel, q, qd, qdd):
    """Outward Newton-Euler recursion (Craig 2006, eqs. 6.45-6.47 for revolute joints).

    Returns lists over links of ω_i, ω̇_i and v̇_i (the acceleration of origin i, gravity
    included as a base acceleration −g), each (3,) in frame i, and the (cos q, sin q)
    arrays. Any argument may be an :class:`Interval`.
    """
    c, s = iv.cos(q), iv.sin(q)
    w = jnp.zeros(3)
    wd = jnp.zeros(3)
    vd = -robot.gravity
    ws, wds, vds = [], [], []
    for i in range(robot.n):
        p = robot.pos[i]
        vd_parent = iv.cross(wd, p) + iv.cross(w, iv.cross(w, p)) + vd
        u = _to_child(robot, i, c, s, w)
        ud = _to_child(robot, i, c, s, wd)
        qdi, qddi = qd[i], qdd[i]
        w = iv.stack([u[0], u[1], u[2] + qdi])
        # u × (q̇ z) = (u_y q̇, −u_x q̇, 0)
        wd = iv.stack([ud[0] + _m(u[1], qdi), ud[1] - _m(u[0], qdi), ud[2] + qddi])
        vd = _to_child(robot, i, c, s, vd_parent)
        ws.append(w)
        wds.append(wd)
        vds.append(vd)
    return ws, wds, vds, (c, s)


def _skew(v):
    z = jnp.zeros(())
    return iv.stack(
        [iv.stack([z, -v[2], v[1]]), iv.stack([v[2], z, -v[0]]), iv.stack([-v[1], v[0], z])]
    )


def _skew_sq(w):
    """S(w)² = w wᵀ − |w|² 1, with squares taken as squares (tight for intervals)."""
    sq = [iv.square(w[k]) for k in range(3)]
    xy, xz, yz = _m(w[0], w[1]), _m(w[0], w[2]), _m(w[1], w[2])
    return iv.stack(
        [
            iv.stack([-(sq[1] + sq[2]), xy, xz]),
            iv.stack([xy, -(sq[0] + sq[2]), yz]),
            iv.stack([xz, yz, -(sq[0] + sq[1])]),
        ]
    )


def _lmat(w):
    """L(w) with L(w) (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) = I w; (3, 6)."""
    z = jnp.zeros(())
    return iv.stack(
        [
            iv.stack([w[0], w[1], w[2], z, z, z]),
            iv.stack([z, w[0], z, w[1], w[2], z]),
            iv.stack([z, z, w[0], z, w[1], w[2]]),
        ]
    )


def _matmul(A, B):
    """A @ B for (..., m, k) @ (..., k, p), any mix of arrays and intervals."""
    if not isinstance(A, Interval) and not isinstance(B, Interval):
        return A @ B
    Bt = B.swapaxes(-1, -2) if isinstance(B, Interval) else jnp.swapaxes(B, -1, -2)
    # (..., m, 1, k) * (..., 1, p, k) summed over k
    a = A[..., :, None, :]
    b = Bt[..., None, :, :]
    return iv.isum(_m(a, b), axis=-1)


def _concat(xs, axis=-1):
    if not any(isinstance(x, Interval) for x in xs):
        return jnp.concatenate(xs, axis=axis)
    xs = [iv.as_interval(x) for x in xs]
    return Interval(
        jnp.concatenate([x.lo for x in xs], axis=axis),
        jnp.concatenate([x.hi for x in xs], axis=axis),
    )


def _wrench_maps(w, wd, vd):
    """A_f, A_n (3, 10): link force and moment about its origin are A π (frame i).

    f = m v̇ + (S(ω̇) + S(ω)²) h,  n = (L(ω̇) + S(ω) L(ω)) I_O − S(v̇) h.
    """
    K = _skew(wd) + _skew_sq(w)
    LI = _lmat(wd) + _matmul(_skew(w), _lmat(w))
    zeros3 = jnp.zeros((3, 1))
    A_f = _concat([vd[:, None], K, jnp.zeros((3, 6))], axis=-1)
    A_n = _concat([zeros3, -_skew(vd), LI], axis=-1)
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
    """Inward recursion: joint torques n_i · z from the links' own wrenches (frame i)."""
    c, s = cs
    f, n_ = None, None
    taus = [None] * robot.n
    for i in reversed(range(robot.n)):
        if f is None:
            f, n_ = f_own[i], n_own[i]
        else:
            Rf = _to_parent(robot, i + 1, c, s, f)
            Rn = _to_parent(robot, i + 1, c, s, n_)
            n_ = n_own[i] + Rn + iv.cross(robot.pos[i + 1], Rf)
            f = f_own[i] + Rf
        taus[i] = n_[2]
    return iv.stack(taus)


def _pi_of(robot: RobotModel):
    """π (n, 10) of a point robot, payload merged into the last link."""
    pi = inertial_pi(robot.mass, robot.com, robot.inertia)
    cp = robot.flange_pos + robot.flange_rot @ robot.payload_com
    Ip = robot.flange_rot @ robot.payload_inertia @ robot.flange_rot.T
    return pi.at[-1].add(inertial_pi(robot.payload_mass, cp, Ip))


def _bary_tau(robot, pi, q, qd, qdd):
    ws, wds, vds, cs = kinematics(robot, q, qd, qdd)
    f_own, n_own = [], []
    for i in range(robot.n):
        A_f, A_n = _wrench_maps(ws[i], wds[i], vds[i])
        f_own.append(iv.matvec(A_f, pi[i]))
        n_own.append(iv.matvec(A_n, pi[i]))
    return _backward(robot, cs, f_own, n_own)


def rnea(robot: RobotModel, q, qd, qdd) -> jax.Array:
    """Joint torques (n,) N m of ``robot`` at state (q, q̇, q̈), each (n,): gravity,
    inertial and Coriolis terms by the Newton-Euler recursion plus friction."""
    q, qd, qdd = (jnp.asarray(x, dtype=jnp.result_type(x, float)) for x in (q, qd, qdd))
    _check_state(robot, q, qd, qdd)
    return _bary_tau(robot, _pi_of(robot), q, qd, qdd) + friction(robot, qd)


def regressor(robot: RobotModel, q, qd, qdd):
    """The joint-torque regressor Y (n, n, 10) with τ_rigid = Σ_j Y[:, j] π_j.

    π_j = (m, m c, I_O) of link j about its joint origin (see ``robot.inertial_pi``);
    Y[i, j] = 0 for j < i. States may be arrays or intervals (then Y is an Interval).
    """
    n = robot.n
    ws, wds, vds, (c, s) = kinematics(robot, q, qd, qdd)
    # World (base) frames of the joint frames.
    Rw, ow = [], []
    R_prev, o_prev = jnp.eye(3), jnp.zeros(3)
    for i in range(n):
        rz = iv.stack(
            [iv.stack([c[i], -s[i], 0.0]), iv.stack([s[i], c[i], 0.0]), jnp.array([0.0, 0.0, 1.0])]
        )
        o = iv.matvec(R_prev, robot.pos[i]) + o_prev
        R = _matmul(_matmul(R_prev, robot.rot[i]), rz)
        Rw.append(R)
        ow.append(o)
        R_prev, o_prev = R, o
    Rw = iv.stack(Rw)  # (n, 3, 3)
    ow = iv.stack(ow)  # (n, 3)
    z = Rw[:, :, 2]  # (n, 3): z_i in the base frame
    RwT = Rw.swapaxes(-1, -2)
    u = iv.matvec(RwT[None, :, :, :], z[:, None, :])  # (i, j, 3) = R_jᵀ z_i
    d = ow[None, :, :] - ow[:, None, :]  # o_j − o_i
    w = iv.matvec(RwT[None, :, :, :], iv.cross(z[:, None, :], d))  # (i, j, 3)
    maps = [_wrench_maps(ws[j], wds[j], vds[j]) for j in range(n)]
    A_f = iv.stack([a for a, _ in maps])  # (n, 3, 10)
    A_n = iv.stack([b for _, b in maps])
    A_fT = A_f.swapaxes(-1, -2)[None]  # (1, j, 10, 3)
    A_nT = A_n.swapaxes(-1, -2)[None]
    Y = iv.matvec(A_nT, u) + iv.matvec(A_fT, w)  # (i, j, 10)
    mask = (jnp.arange(n)[:, None] <= jnp.arange(n)[None, :]).astype(float)[..., None]
    return Y * mask


def _naive_tau(box: ParamBox, q, qd, qdd):
    """The paper's IA-RNEA: intervals on m, c, I_c through the CoM-form recursion."""
    robot = box.nominal
    ws, wds, vds, cs = kinematics(robot, q, qd, qdd)
    n = robot.n
    cp = robot.flange_pos + robot.flange_rot @ box.payload_com
    Ip = box.payload_mass * (box.payload_gyration**2)  # isotropic, so no rotation needed
    f_own, n_own = [], []
    for i in range(n):
        w, wd, vd = ws[i], wds[i], vds[i]
        bodies = [(box.mass[i], box.com[i], box.inertia[i])]
        if i == n - 1:
            bodies.append((box.payload_mass, cp, Ip * jnp.eye(3)))
        f_i, n_i = None, None
        for m, c, I in bodies:
            acc = vd + iv.cross(wd, c) + iv.cross(w, iv.cross(w, c))
            F = _m(m, acc)
            N = iv.matvec(I, wd) + iv.cross(w, iv.matvec(I, w)) + iv.cross(c, F)
            f_i = F if f_i is None else f_i + F
            n_i = N if n_i is None else n_i + N
        f_own.append(f_i)
        n_own.append(n_i)
    return _backward(robot, cs, f_own, n_own)


def _unit_pi_quadratic(Y):
    """φ(c) = Y · π(unit mass at c) = Y0 + b·c + cᵀ Q c, from regressor rows (..., 10)."""
    b = Y[..., 1:4]
    Y4, Y5, Y6, Y7, Y8, Y9 = (Y[..., k] for k in range(4, 10))
    # I_O of a unit mass at c: Ixx = cy² + cz², Ixy = −cx cy, ... (the parallel-axis term)
    Q = iv.stack(
        [
            iv.stack([Y7 + Y9, -0.5 * Y5, -0.5 * Y6], axis=-1),
            iv.stack([-0.5 * Y5, Y4 + Y9, -0.5 * Y8], axis=-1),
            iv.stack([-0.5 * Y6, -0.5 * Y8, Y4 + Y7], axis=-1),
        ],
        axis=-2,
    )
    return Y[..., 0], b, Q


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
    Y = regressor(robot, q, qd, qdd)  # (i, j, 10)
    Y0, b, Q = _unit_pi_quadratic(Y)
    c0, r = box.com.mid, box.com.rad  # (n, 3) per link j
    Qc0 = iv.matvec(Q, c0[None])
    phi0 = Y0 + iv.dot(b, c0[None]) + iv.dot(Qc0, c0[None])
    grad = b + 2.0 * Qc0
    rad = jnp.sum(iv.abs_max(grad) * r[None], -1) + jnp.einsum(
        "ijkl,jk,jl->ij", iv.abs_max(Q), r, r
    )
    if iv.rounding_enabled():
        eps = jnp.finfo(rad.dtype).eps
        mag = (
            iv.abs_max(Y0)
            + jnp.sum(iv.abs_max(b) * jnp.abs(c0[None]), -1)
            + jnp.einsum("ijkl,jk,jl->ij", iv.abs_max(Q), jnp.abs(c0), jnp.abs(c0))
        )
        # φ(c0) and the radius are float sums of ~20 terms when Y is real.
        rad = rad * (1 + 16 * eps) + 32 * eps * mag + jnp.finfo(rad.dtype).tiny
    phi = iv.as_interval(phi0)
    phi = Interval(phi.lo - rad, phi.hi + rad)
    phi = Interval(iv._down(phi.lo), iv._up(phi.hi))
    mass_term = box.mass[None, :] * phi  # (i, j)
    I = box.inertia
    Ivec = iv.stack([I[:, 0, 0], I[:, 0, 1], I[:, 0, 2], I[:, 1, 1], I[:, 1, 2], I[:, 2, 2]], -1)
    inertia_term = iv.dot(Y[..., 4:10], Ivec[None])  # (i, j)
    mask = (jnp.arange(n)[:, None] <= jnp.arange(n)[None, :]).astype(float)
    tau = iv.isum((mass_term + inertia_term) * mask, axis=-1)
    from rssm_jax.robot import _payload_pi

    unit_payload = _payload_pi(robot, jnp.asarray(1.0), box.payload_com, box.payload_gyration)
    return tau + box.payload_mass * iv.dot(Y[:, n - 1, :], unit_payload)


def ia_rnea(box: ParamBox, q, qd, qdd, method: str = "regressor") -> Interval:
    """Interval joint torques (n,) enclosing ``rnea`` of every robot in ``box``.

    q, qd, qdd: (n,) arrays or Intervals (then every state in the boxes is covered).
    method: "naive" (the paper's IA-RNEA), "barycentric" or "regressor" (tightest; the
    hull over the (m, c, I_c) box to O(r²) in the CoM radius, for point states). Friction
    over its box is included.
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
    return iv.as_interval(tau) + ia_friction(box.fv, box.fc, qd)
