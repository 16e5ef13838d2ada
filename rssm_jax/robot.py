"""Robot models: the Panda of the paper's Table A1, MJCF import/export, parameter boxes.

A :class:`RobotModel` is a serial chain of ``n`` revolute joints. Joint frame ``i`` sits at
the joint axis with its z-axis along it; its pose in frame ``i-1`` (frame ``-1`` is the
base) is the fixed transform ``(rot[i], pos[i])`` followed by ``Rz(q_i)``. Modified
Denavit-Hartenberg rows (Craig 2006) and MJCF hinge chains both map to this form.

Inertial parameters of link ``i`` are given in its joint frame: mass ``m`` (kg), centre of
mass ``com`` (m) and inertia ``inertia`` (kg m², about the CoM, joint-frame axes). The
payload is one rigid body on the flange frame (link 8 of Table A1, d = 0.107 m): its CoM
and inertia are given in the flange frame.

Uncertainty (paper Sect. 4.1) is a box of parameters relative to nominal, see
:class:`Uncertainty` and :func:`param_box`; :func:`sample_params` draws a physically
consistent robot inside that box.
"""

from __future__ import annotations

import dataclasses
import os
import xml.etree.ElementTree as ET

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax import interval as iv
from rssm_jax._util import static as _static
from rssm_jax.interval import Interval

__all__ = [
    "RobotModel",
    "Uncertainty",
    "ParamBox",
    "panda",
    "from_mdh",
    "from_mjcf",
    "to_mjcf",
    "param_box",
    "sample_params",
    "inertial_pi",
    "payload_pi",
    "pi_to_inertial",
    "is_physically_consistent",
]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RobotModel:
    """A serial chain of ``n`` revolute joints about their local z-axes.

    Attributes (``n`` joints):
      rot: (n, 3, 3) rotation of joint frame i (at q_i = 0) in frame i-1.
      pos: (n, 3) origin of joint frame i in frame i-1 (m).
      mass: (n,) link masses (kg).
      com: (n, 3) link CoMs in their joint frames (m).
      inertia: (n, 3, 3) link inertias about their CoMs, joint-frame axes (kg m²).
      fv: (n,) viscous friction (N m s/rad); fc: (n,) Coulomb friction (N m).
      tau_max: (n,) torque limits (N m); qd_max: (n,) velocity limits (rad/s).
      q_lo, q_hi: (n,) joint ranges (rad).
      flange_rot, flange_pos: (3, 3), (3,) the flange frame in the last joint frame.
      payload_mass: () payload mass (kg); payload_com: (3,) its CoM in the flange frame;
      payload_inertia: (3, 3) about its CoM, flange axes.
      tool_pos: (3,) the tool point in the flange frame (m).
      gravity: (3,) gravity in the base frame (m/s²).
      name: static label.
    """

    rot: jax.Array
    pos: jax.Array
    mass: jax.Array
    com: jax.Array
    inertia: jax.Array
    fv: jax.Array
    fc: jax.Array
    tau_max: jax.Array
    qd_max: jax.Array
    q_lo: jax.Array
    q_hi: jax.Array
    flange_rot: jax.Array
    flange_pos: jax.Array
    payload_mass: jax.Array
    payload_com: jax.Array
    payload_inertia: jax.Array
    tool_pos: jax.Array
    gravity: jax.Array
    name: str = _static(default="robot")

    @property
    def n(self) -> int:
        return self.mass.shape[-1]

    def replace(self, **kw) -> RobotModel:
        return dataclasses.replace(self, **kw)


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Relative parameter bounds (paper Sect. 4.1) and the payload range.

    mass, inertia: relative half-width on each link mass and each inertia element.
    com: relative half-width on each CoM coordinate. friction: on fv and fc.
    payload_mass: (lo, hi) kg. payload_com: (3,) payload CoM in the flange frame (m).
    payload_radius_of_gyration: k (m); payload inertia m k² about its CoM (isotropic).
    A relative bound b gives the box x ± b|x| elementwise.
    """

    mass: float = 0.05
    com: float = 0.025
    inertia: float = 0.05
    friction: float = 0.10
    payload_mass: tuple[float, float] = (0.0, 0.0)
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.05)
    payload_radius_of_gyration: float = 0.05

    def __post_init__(self):
        for f in ("mass", "com", "inertia", "friction"):
            v = getattr(self, f)
            if not (np.isfinite(v) and 0.0 <= v < 1.0):
                raise ValueError(f"Uncertainty.{f} = {v!r}: need a relative bound in [0, 1)")
        lo, hi = self.payload_mass
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 <= lo <= hi):
            raise ValueError(
                f"Uncertainty.payload_mass = {self.payload_mass!r}: need 0 <= lo <= hi (kg)"
            )
        if len(self.payload_com) != 3 or not np.all(np.isfinite(self.payload_com)):
            raise ValueError(
                f"Uncertainty.payload_com = {self.payload_com!r}: need 3 finite numbers (m)"
            )
        k = self.payload_radius_of_gyration
        if not (np.isfinite(k) and k >= 0.0):
            raise ValueError(f"Uncertainty.payload_radius_of_gyration = {k!r}: need k >= 0 (m)")

    @staticmethod
    def none() -> Uncertainty:
        """No uncertainty and no payload: the nominal model as a degenerate box."""
        return Uncertainty(mass=0.0, com=0.0, inertia=0.0, friction=0.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ParamBox:
    """Interval dynamic parameters around a nominal robot.

    nominal: the RobotModel whose kinematics, limits and nominal parameters are used.
    mass (n,), com (n, 3), inertia (n, 3, 3), fv (n,), fc (n,): Interval boxes of the
      link parameters (inertia about the CoM, joint-frame axes).
    payload_mass: Interval () kg; payload_com (3,) flange frame; payload_gyration () m.
    pi: Interval (n, 10) barycentric parameters (m, m c, I_O) of each link about its
      joint origin, payload merged into the last link: a sound enclosure of their image
      over the (m, c, I_c) box. Order: m, hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz.
    """

    nominal: RobotModel
    mass: Interval
    com: Interval
    inertia: Interval
    fv: Interval
    fc: Interval
    payload_mass: Interval
    payload_com: jax.Array
    payload_gyration: jax.Array
    pi: Interval


# --------------------------------------------------------------------------------------
# Small rigid-body helpers
# --------------------------------------------------------------------------------------


def _rotx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _skew_sq(c):
    """|c|² I − c cᵀ for (..., 3) arrays or intervals (the parallel-axis matrix)."""
    x, y, z = c[..., 0], c[..., 1], c[..., 2]
    xx, yy, zz = iv.square(x), iv.square(y), iv.square(z)
    xy, xz, yz = iv.mul(x, y), iv.mul(x, z), iv.mul(y, z)
    return xx, yy, zz, xy, xz, yz


def inertial_pi(mass, com, inertia):
    """Barycentric parameters π = (m, m c, I_O) of a body, I_O about the frame origin.

    mass (...,), com (..., 3), inertia (..., 3, 3) about the CoM; arrays or Intervals.
    Returns (..., 10) in the order m, hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz. With
    intervals each element is evaluated with every variable once (products of
    independent intervals), so the result is the exact box hull of the image.
    """
    h = [iv.mul(mass, com[..., k]) for k in range(3)]
    xx, yy, zz, xy, xz, yz = _skew_sq(com)
    I = inertia
    Ixx = I[..., 0, 0] + iv.mul(mass, yy + zz)
    Iyy = I[..., 1, 1] + iv.mul(mass, xx + zz)
    Izz = I[..., 2, 2] + iv.mul(mass, xx + yy)
    Ixy = I[..., 0, 1] - iv.mul(mass, xy)
    Ixz = I[..., 0, 2] - iv.mul(mass, xz)
    Iyz = I[..., 1, 2] - iv.mul(mass, yz)
    return iv.stack([mass, *h, Ixx, Ixy, Ixz, Iyy, Iyz, Izz], axis=-1)


def pi_to_inertial(pi):
    """Inverse of :func:`inertial_pi` for real arrays: (..., 10) -> mass, com, inertia."""
    pi = jnp.asarray(pi)
    m = pi[..., 0]
    safe_m = jnp.where(m > 0, m, 1.0)
    c = jnp.where((m > 0)[..., None], pi[..., 1:4] / safe_m[..., None], 0.0)
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = (pi[..., k] for k in range(4, 10))
    IO = jnp.stack(
        [
            jnp.stack([Ixx, Ixy, Ixz], -1),
            jnp.stack([Ixy, Iyy, Iyz], -1),
            jnp.stack([Ixz, Iyz, Izz], -1),
        ],
        -2,
    )
    cc = jnp.einsum("...i,...j->...ij", c, c)
    par = jnp.einsum("...,...ij->...ij", jnp.sum(c * c, -1), jnp.eye(3)) - cc
    return m, c, IO - m[..., None, None] * par


def is_physically_consistent(mass, inertia, tol: float = 0.0) -> jax.Array:
    """m >= 0 and the inertia about the CoM symmetric positive semi-definite with its
    principal moments satisfying the triangle inequality (each <= sum of the others).
    numpy arrays in, numpy out (host-side validation compiles nothing); else jax."""
    xp = np if isinstance(mass, np.ndarray) and isinstance(inertia, np.ndarray) else jnp
    ev = xp.linalg.eigvalsh(0.5 * (inertia + xp.swapaxes(inertia, -1, -2)))
    tri = ev[..., 0] + ev[..., 1] >= ev[..., 2] - tol
    return (mass >= 0) & (ev[..., 0] >= -tol) & tri


# --------------------------------------------------------------------------------------
# The Panda (paper Table A1)
# --------------------------------------------------------------------------------------

# Modified DH rows (alpha_{i-1}, a_{i-1}, d_i, theta offset); row 8 is the flange.
_PANDA_MDH = np.array(
    [
        [0.0, 0.0, 0.333, 0.0],
        [-np.pi / 2, 0.0, 0.0, 0.0],
        [np.pi / 2, 0.0, 0.316, 0.0],
        [np.pi / 2, 0.0825, 0.0, 0.0],
        [-np.pi / 2, -0.0825, 0.384, 0.0],
        [np.pi / 2, 0.0, 0.0, 0.0],
        [np.pi / 2, 0.088, 0.0, 0.0],
        [0.0, 0.0, 0.107, 0.0],
    ]
)
_PANDA_MASS = np.array([4.970684, 0.646926, 3.228604, 3.587895, 3.587895, 1.666555, 7.35522e-1])
_PANDA_COM = np.array(
    [
        [3.875e-3, 2.081e-3, -0.04762],
        [-3.141e-3, -2.872e-2, 3.495e-3],
        [2.7518e-2, 3.9252e-2, -6.6502e-2],
        [-5.317e-2, 1.04419e-1, 2.7454e-2],
        [-1.1953e-2, 4.1065e-2, -3.8437e-2],
        [6.0149e-2, -1.4117e-2, -1.0517e-2],
        [1.0517e-2, -4.252e-3, 6.1597e-2],
    ]
)
# Ixx, Ixy, Ixz, Iyy, Iyz, Izz
_PANDA_INERTIA = np.array(
    [
        [7.1466e-1, -1.7908e-4, 7.6892e-3, 7.1796e-1, 1.9662e-2, 9.2132e-3],
        [8.5035e-3, -3.9250e-3, 1.0261e-2, 2.8124e-2, 7.6893e-4, 2.6535e-2],
        [5.6494e-2, -8.2483e-3, -5.4876e-3, 5.2878e-2, -4.3773e-3, 1.8249e-2],
        [6.7677e-2, 2.7716e-2, 3.9054e-3, 3.2399e-2, -1.6445e-3, 7.7586e-2],
        [3.9428e-2, -1.5152e-3, -4.6002e-3, 3.1460e-2, 2.1641e-3, 1.0870e-2],
        [2.4805e-3, 1.5241e-3, -1.0376e-4, 1.0568e-2, 9.3569e-5, 1.1795e-2],
        [1.5320e-2, -3.9511e-4, -1.6725e-3, 1.2899e-2, -5.4836e-4, 4.9097e-3],
    ]
)
_PANDA_FV = np.array([0.0853, 0.8687, 0.0597, 0.1877, 0.0896, 0.0172, 0.0499])
_PANDA_FC = np.array([0.1506, 3.1571, 0.2381, 0.3726, 0.2950, 0.1281, 0.2133])
_PANDA_TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
_PANDA_QD_MAX = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
_PANDA_Q_LO = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
_PANDA_Q_HI = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])


def _sym(v):
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = (v[..., k] for k in range(6))
    return np.stack(
        [
            np.stack([Ixx, Ixy, Ixz], -1),
            np.stack([Ixy, Iyy, Iyz], -1),
            np.stack([Ixz, Iyz, Izz], -1),
        ],
        -2,
    )


def _mdh_transform(alpha, a, d, offset):
    """Fixed part (R, p) of RotX(α)·TransX(a)·TransZ(d)·RotZ(offset); RotZ(q) follows."""
    R = _rotx(alpha) @ _rotz(offset)
    p = np.array([a, -np.sin(alpha) * d, np.cos(alpha) * d])
    return R, p


def _check_shape(name, x, shape):
    x = np.asarray(x, dtype=float)
    if x.shape != tuple(shape):
        raise ValueError(f"{name}: expected shape {tuple(shape)}, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name}: must be finite")
    return x


def from_mdh(
    mdh,
    mass,
    com,
    inertia,
    fv,
    fc,
    tau_max,
    qd_max,
    q_lo,
    q_hi,
    flange=None,
    tool_pos=(0.0, 0.0, 0.0),
    gravity=(0.0, 0.0, -9.81),
    name: str = "robot",
) -> RobotModel:
    """A RobotModel from modified DH rows (α_{i-1}, a_{i-1}, d_i, θ_i offset), n × 4.

    inertia: (n, 3, 3) or (n, 6) as (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) about the CoM.
    flange: an optional MDH row for the flange frame (no joint). Validates every input.
    """
    mdh = np.asarray(mdh, dtype=float)
    if mdh.ndim != 2 or mdh.shape[1] != 4 or mdh.shape[0] < 1:
        raise ValueError(f"mdh: expected shape (n, 4), got {mdh.shape}")
    n = mdh.shape[0]
    mass = _check_shape("mass", mass, (n,))
    if np.any(mass < 0):
        raise ValueError(f"mass: link masses must be >= 0 kg, got {mass.tolist()}")
    com = _check_shape("com", com, (n, 3))
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape == (n, 6):
        inertia = _sym(inertia)
    inertia = _check_shape("inertia", inertia, (n, 3, 3))
    if not np.allclose(inertia, np.swapaxes(inertia, -1, -2)):
        raise ValueError("inertia: each link inertia must be symmetric")
    ok = is_physically_consistent(mass, inertia, 1e-12)
    if not np.all(ok):
        raise ValueError(
            f"inertia: links {np.flatnonzero(~ok).tolist()} are not physically consistent "
            "(need positive semi-definite, principal moments obeying the triangle inequality)"
        )
    vals = {}
    for key, v in dict(fv=fv, fc=fc, tau_max=tau_max, qd_max=qd_max).items():
        v = _check_shape(key, v, (n,))
        if np.any(v < 0) or (key in ("tau_max", "qd_max") and np.any(v <= 0)):
            raise ValueError(f"{key}: must be {'> 0' if 'max' in key else '>= 0'}, got {v}")
        vals[key] = v
    q_lo = _check_shape("q_lo", q_lo, (n,))
    q_hi = _check_shape("q_hi", q_hi, (n,))
    if np.any(q_lo > q_hi):
        raise ValueError(f"q_lo > q_hi at joints {np.flatnonzero(q_lo > q_hi).tolist()}")
    Rs, ps = zip(*(_mdh_transform(*row) for row in mdh), strict=True)
    if flange is None:
        fR, fp = np.eye(3), np.zeros(3)
    else:
        fR, fp = _mdh_transform(*np.asarray(flange, dtype=float))
    host = dict(
        rot=np.stack(Rs),
        pos=np.stack(ps),
        mass=mass,
        com=com,
        inertia=inertia,
        **vals,
        q_lo=q_lo,
        q_hi=q_hi,
        flange_rot=fR,
        flange_pos=fp,
        payload_mass=np.float64(0.0),
        payload_com=np.zeros(3),
        payload_inertia=np.zeros((3, 3)),
        tool_pos=_check_shape("tool_pos", tool_pos, (3,)),
        gravity=_check_shape("gravity", gravity, (3,)),
    )
    # device_put, not jnp.asarray: no op to compile (on a GPU each compiled ~50 ms).
    return RobotModel(**jax.device_put(host), name=name)


def panda(tool_length: float = 0.0) -> RobotModel:
    """The Franka Emika Panda of the paper's Table A1 (no payload).

    Kinematics and inertial parameters from Table A1 (modified DH, row 8 = flange at
    d = 0.107 m), torque limits 87 (1-4) / 12 (5-7) N m, velocity limits 2.175 / 2.61 rad/s
    and Franka's joint ranges. ``tool_length`` places the tool point on the flange z-axis.
    """
    return from_mdh(
        _PANDA_MDH[:7],
        _PANDA_MASS,
        _PANDA_COM,
        _PANDA_INERTIA,
        _PANDA_FV,
        _PANDA_FC,
        _PANDA_TAU_MAX,
        _PANDA_QD_MAX,
        _PANDA_Q_LO,
        _PANDA_Q_HI,
        flange=_PANDA_MDH[7],
        tool_pos=(0.0, 0.0, float(tool_length)),
        name="panda",
    )


# --------------------------------------------------------------------------------------
# Parameter boxes and sampling
# --------------------------------------------------------------------------------------


def _rel_box(x, b) -> Interval:
    x = jnp.asarray(x)
    r = b * jnp.abs(x)
    return Interval(x - r, x + r)


def param_box(robot: RobotModel, unc: Uncertainty) -> ParamBox:
    """The box of dynamic parameters of paper Sect. 4.1 around ``robot``.

    Link masses, CoM coordinates and inertia elements (about the CoM) get ±unc.mass,
    ±unc.com, ±unc.inertia relative to nominal; fv and fc ±unc.friction; the payload
    mass is [lo, hi] kg at ``unc.payload_com`` (flange frame) with inertia m k². The
    barycentric box ``pi`` encloses the image of that box (outward rounded).
    """
    if not isinstance(unc, Uncertainty):
        raise TypeError(f"param_box: unc must be an Uncertainty, got {type(unc).__name__}")
    mass = _rel_box(robot.mass, unc.mass)
    mass = Interval(jnp.maximum(mass.lo, 0.0), mass.hi)
    com = _rel_box(robot.com, unc.com)
    inertia = _rel_box(robot.inertia, unc.inertia)
    fv = _rel_box(robot.fv, unc.friction)
    fc = _rel_box(robot.fc, unc.friction)
    pm = Interval(jnp.asarray(unc.payload_mass[0], float), jnp.asarray(unc.payload_mass[1], float))
    pc = jnp.asarray(unc.payload_com, float)
    k = jnp.asarray(unc.payload_radius_of_gyration, float)
    pi = inertial_pi(mass, com, inertia)
    pi_payload = payload_pi(robot, pm, pc, k)
    pi_last = pi[-1] + pi_payload
    pi = Interval(pi.lo.at[-1].set(pi_last.lo), pi.hi.at[-1].set(pi_last.hi))
    return ParamBox(robot, mass, com, inertia, fv, fc, pm, pc, k, pi)


def payload_pi(robot: RobotModel, mass, com_f, k):
    """π of the payload about the last joint origin: m·(1, c, k² 1 + |c|² 1 − c cᵀ)."""
    c = robot.flange_pos + robot.flange_rot @ com_f
    unit = inertial_pi(jnp.asarray(1.0), c, (k * k) * jnp.eye(3))
    return mass * unit


def _uniform(key, box: Interval):
    return box.lo + jax.random.uniform(key, box.shape, dtype=box.lo.dtype) * (box.hi - box.lo)


def sample_params(key: jax.Array, box: ParamBox, tries: int = 16) -> RobotModel:
    """A RobotModel drawn uniformly inside ``box`` with physically consistent links.

    Masses, CoMs, inertia elements and friction are uniform in their intervals; each
    link's inertia is redrawn (up to ``tries`` candidates, vectorised) until it is
    positive definite and obeys the triangle inequality; the nominal inertia, which
    ``from_mdh`` checked, is the fallback. The payload mass is uniform in its interval,
    with inertia m k² about its CoM. jit- and vmap-compatible.
    """
    nom = box.nominal
    k_m, k_c, k_i, k_v, k_f, k_p = jax.random.split(key, 6)
    mass = _uniform(k_m, box.mass)
    com = _uniform(k_c, box.com)
    cand = jax.vmap(lambda kk: _uniform(kk, box.inertia))(jax.random.split(k_i, tries))
    cand = 0.5 * (cand + jnp.swapaxes(cand, -1, -2))  # (tries, n, 3, 3), still in the box
    ok = is_physically_consistent(mass[None], cand, 0.0) & jnp.all(
        jnp.linalg.eigvalsh(cand) > 0, axis=-1
    )
    first = jnp.argmax(ok, axis=0)  # (n,)
    any_ok = jnp.any(ok, axis=0)
    pick = jnp.take_along_axis(cand, first[None, :, None, None], axis=0)[0]
    inertia = jnp.where(any_ok[:, None, None], pick, nom.inertia)
    pm = _uniform(k_p, box.payload_mass)
    return nom.replace(
        mass=mass,
        com=com,
        inertia=inertia,
        fv=_uniform(k_v, box.fv),
        fc=_uniform(k_f, box.fc),
        payload_mass=pm,
        payload_com=box.payload_com,
        payload_inertia=pm * box.payload_gyration**2 * jnp.eye(3),
    )


# --------------------------------------------------------------------------------------
# MJCF export and import
# --------------------------------------------------------------------------------------


def _quat_from_mat(R):
    """(w, x, y, z) of a rotation matrix (numpy)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q


def _fmt(v):
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _inertia_attr(I):
    # MuJoCo rejects a zero fullinertia but takes a zero diaginertia (a massless body).
    if not np.any(I):
        return {"diaginertia": "0 0 0"}
    return {"fullinertia": _fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}


def to_mjcf(robot: RobotModel, timestep: float = 0.001) -> str:
    """An MJCF model of ``robot`` that MuJoCo compiles, for the MJX plant and the oracles.

    Bodies ``link1..linkN`` nest along the chain with hinge joints ``joint1..`` about their
    local z (armature and damping 0, so ``mj_inverse`` is the rigid-body inverse dynamics),
    one torque motor per joint limited to ±tau_max, a body ``payload`` on the flange, sites
    ``flange`` and ``tool``. Friction, velocity limits and the name travel in ``<custom>``
    numerics, so ``from_mjcf(to_mjcf(r))`` gives back ``r``. Contacts are disabled.
    """
    r = jax.tree.map(np.asarray, robot)
    n = r.mass.shape[0]
    root = ET.Element("mujoco", model=robot.name)
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    opt = ET.SubElement(root, "option", timestep=repr(float(timestep)), gravity=_fmt(r.gravity))
    ET.SubElement(opt, "flag", contact="disable")
    custom = ET.SubElement(root, "custom")
    for key in ("fv", "fc", "qd_max"):
        ET.SubElement(custom, "numeric", name=f"rssm_{key}", data=_fmt(getattr(r, key)))
    ET.SubElement(custom, "numeric", name="rssm_tool_pos", data=_fmt(r.tool_pos))
    world = ET.SubElement(root, "worldbody")
    parent = world
    for i in range(n):
        body = ET.SubElement(
            parent,
            "body",
            name=f"link{i + 1}",
            pos=_fmt(r.pos[i]),
            quat=_fmt(_quat_from_mat(r.rot[i])),
        )
        ET.SubElement(
            body,
            "joint",
            name=f"joint{i + 1}",
            type="hinge",
            axis="0 0 1",
            range=_fmt([r.q_lo[i], r.q_hi[i]]),
            armature="0",
            damping="0",
        )
        ET.SubElement(
            body,
            "inertial",
            pos=_fmt(r.com[i]),
            mass=repr(float(r.mass[i])),
            **_inertia_attr(r.inertia[i]),
        )
        parent = body
    flange = ET.SubElement(
        parent,
        "body",
        name="flange",
        pos=_fmt(r.flange_pos),
        quat=_fmt(_quat_from_mat(r.flange_rot)),
    )
    ET.SubElement(flange, "site", name="flange", pos="0 0 0", size="0.005")
    ET.SubElement(flange, "site", name="tool", pos=_fmt(r.tool_pos), size="0.005")
    payload = ET.SubElement(flange, "body", name="payload", pos="0 0 0")
    ET.SubElement(
        payload,
        "inertial",
        pos=_fmt(r.payload_com),
        mass=repr(float(r.payload_mass)),
        **_inertia_attr(r.payload_inertia),
    )
    act = ET.SubElement(root, "actuator")
    for i in range(n):
        lim = float(r.tau_max[i])
        ET.SubElement(
            act,
            "motor",
            name=f"motor{i + 1}",
            joint=f"joint{i + 1}",
            gear="1",
            ctrlrange=_fmt([-lim, lim]),
            forcerange=_fmt([-lim, lim]),
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def _load_mjcf(xml_or_path):
    import mujoco

    if isinstance(xml_or_path, os.PathLike) or (
        isinstance(xml_or_path, str) and not xml_or_path.lstrip().startswith("<")
    ):
        path = os.fspath(xml_or_path)
        if not os.path.exists(path):
            raise FileNotFoundError(f"from_mjcf: no such file: {path}")
        return mujoco.MjModel.from_xml_path(path)
    return mujoco.MjModel.from_xml_string(xml_or_path)


def from_mjcf(
    xml_or_path,
    tool_site: str | None = None,
    payload_body: str = "payload",
    flange_site: str = "flange",
) -> RobotModel:
    """A RobotModel from an MJCF serial chain of hinge joints (any axes and orientations).

    Each moving body carries exactly one hinge; bodies without joints are welded to their
    parent link (their inertia merged in), except the one named ``payload_body``, which
    becomes the payload. Joint frames are put at the hinge anchor with z along its axis.
    The flange is the site ``flange_site`` if present (else the last joint frame), the
    tool point the site ``tool_site`` (default ``"tool"`` if present, else the flange).
    Torque limits come from the joint's motor ``forcerange``/``ctrlrange`` (or
    ``actuatorfrcrange``), friction and velocity limits from ``rssm_*`` custom numerics
    when present (else zero friction and 2.0 rad/s). Raises on ball, slide or free joints,
    on branching chains and on bodies with more than one joint.
    """
    import mujoco

    m = _load_mjcf(xml_or_path)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)  # q = qpos0; the chain's rest pose defines q = 0
    names = {
        int(mujoco.mjtJoint.mjJNT_FREE): "free",
        int(mujoco.mjtJoint.mjJNT_BALL): "ball",
        int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    }
    for j in range(m.njnt):
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"
            raise ValueError(
                f"from_mjcf: joint '{jname}' is a {names[int(m.jnt_type[j])]} joint; "
                "only hinge joints are supported"
            )
    if np.any(m.qpos0 != 0):
        raise ValueError("from_mjcf: joints with a non-zero reference (qpos0/ref) are unsupported")
    if m.njnt == 0:
        raise ValueError("from_mjcf: the model has no joints")
    pay_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, payload_body)
    # The chain: bodies with a joint, each the descendant of the previous one.
    link_of_body = np.full(m.nbody, -1)
    chain = []
    for b in range(1, m.nbody):
        nj = m.body_jntnum[b]
        parent_link = link_of_body[m.body_parentid[b]]
        if nj > 1:
            bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
            raise ValueError(f"from_mjcf: body '{bname}' has {nj} joints; need at most one")
        if nj == 1:
            if len(chain) and parent_link != len(chain) - 1:
                bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
                raise ValueError(
                    f"from_mjcf: body '{bname}' branches the chain; need a serial chain"
                )
            if not len(chain) and parent_link != -1:
                raise ValueError("from_mjcf: unexpected chain structure")
            chain.append(b)
            link_of_body[b] = len(chain) - 1
        else:
            link_of_body[b] = parent_link
    n = len(chain)
    # World frames of the joint frames at q = 0.
    W_R, W_p = [], []
    for b in chain:
        j = m.body_jntadr[b]
        axis = d.xaxis[j] / np.linalg.norm(d.xaxis[j])
        W_R.append(_frame_with_z(axis, d.xmat[b].reshape(3, 3)))
        W_p.append(d.xanchor[j].copy())
    rot, pos = [], []
    prev_R, prev_p = np.eye(3), np.zeros(3)
    for R, p in zip(W_R, W_p, strict=True):
        rot.append(prev_R.T @ R)
        pos.append(prev_R.T @ (p - prev_p))
        prev_R, prev_p = R, p
    # Link inertias: every body welded to a link, in that link's joint frame.
    pis = np.zeros((n, 10))
    pay = (0.0, np.zeros(3), np.zeros((3, 3)))
    for b in range(1, m.nbody):
        li = link_of_body[b]
        if li < 0:
            continue
        R, p = W_R[li], W_p[li]
        c = R.T @ (d.xipos[b] - p)
        Rb = R.T @ d.ximat[b].reshape(3, 3)
        Ic = Rb @ np.diag(m.body_inertia[b]) @ Rb.T
        if b == pay_id:
            pay = (float(m.body_mass[b]), c, Ic)
            continue
        if m.body_mass[b] == 0 and not np.any(m.body_inertia[b]):
            continue
        pis[li] += np.asarray(
            inertial_pi(jnp.asarray(m.body_mass[b]), jnp.asarray(c), jnp.asarray(Ic))
        )
    mass, com, inertia = (np.asarray(x) for x in pi_to_inertial(jnp.asarray(pis)))
    # Flange and tool.
    fR, fp = np.eye(3), np.zeros(3)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, flange_site)
    R_last, p_last = W_R[-1], W_p[-1]
    if sid >= 0:
        fR = R_last.T @ d.site_xmat[sid].reshape(3, 3)
        fp = R_last.T @ (d.site_xpos[sid] - p_last)
    tool_pos = np.zeros(3)
    tname = tool_site if tool_site is not None else "tool"
    tid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, tname)
    if tid >= 0:
        tool_pos = fR.T @ (R_last.T @ (d.site_xpos[tid] - p_last) - fp)
    elif tool_site is not None:
        raise ValueError(f"from_mjcf: no site named '{tool_site}'")
    pm, pc, pI = pay
    if pay_id >= 0:  # payload CoM and inertia from the last joint frame into the flange frame
        pc = fR.T @ (pc - fp)
        pI = fR.T @ pI @ fR
    # Limits and friction.
    jids = [m.body_jntadr[b] for b in chain]
    tau_max = np.full(n, np.inf)
    for a in range(m.nu):
        j = m.actuator_trnid[a, 0]
        if j in jids:
            k = jids.index(j)
            gear = abs(m.actuator_gear[a, 0])
            lims = []
            if m.actuator_forcelimited[a]:
                lims.append(np.max(np.abs(m.actuator_forcerange[a])))
            if m.actuator_ctrllimited[a]:
                lims.append(gear * np.max(np.abs(m.actuator_ctrlrange[a])))
            if lims:
                tau_max[k] = min(tau_max[k], min(lims))
    for k, j in enumerate(jids):
        if m.jnt_actfrclimited[j]:
            tau_max[k] = min(tau_max[k], np.max(np.abs(m.jnt_actfrcrange[j])))
    if np.any(~np.isfinite(tau_max)):
        missing = [k + 1 for k in range(n) if not np.isfinite(tau_max[k])]
        raise ValueError(
            f"from_mjcf: joints {missing} have no torque limit (motor force/ctrl range)"
        )
    q_lo = np.array([m.jnt_range[j, 0] if m.jnt_limited[j] else -np.pi for j in jids])
    q_hi = np.array([m.jnt_range[j, 1] if m.jnt_limited[j] else np.pi for j in jids])

    def numeric(name, default):
        nid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_NUMERIC, name)
        if nid < 0:
            return default
        adr, size = m.numeric_adr[nid], m.numeric_size[nid]
        return np.array(m.numeric_data[adr : adr + size])

    if tool_site is None and tid < 0:
        tool_pos = numeric("rssm_tool_pos", tool_pos)
    model_name = bytes(m.names[: m.names.index(b"\0")]).decode()  # the model name leads names
    return RobotModel(
        rot=jnp.asarray(np.stack(rot)),
        pos=jnp.asarray(np.stack(pos)),
        mass=jnp.asarray(mass),
        com=jnp.asarray(com),
        inertia=jnp.asarray(inertia),
        fv=jnp.asarray(numeric("rssm_fv", np.zeros(n))),
        fc=jnp.asarray(numeric("rssm_fc", np.zeros(n))),
        tau_max=jnp.asarray(tau_max),
        qd_max=jnp.asarray(numeric("rssm_qd_max", np.full(n, 2.0))),
        q_lo=jnp.asarray(q_lo),
        q_hi=jnp.asarray(q_hi),
        flange_rot=jnp.asarray(fR),
        flange_pos=jnp.asarray(fp),
        payload_mass=jnp.asarray(pm),
        payload_com=jnp.asarray(pc),
        payload_inertia=jnp.asarray(pI),
        tool_pos=jnp.asarray(tool_pos),
        gravity=jnp.asarray(np.array(m.opt.gravity)),
        name=model_name or "robot",
    )


def _frame_with_z(axis, R_body):
    """A rotation whose z is ``axis``, x chosen from the body's axes for a stable frame."""
    z = axis
    for cand in (R_body[:, 0], R_body[:, 1], R_body[:, 2]):
        x = cand - np.dot(cand, z) * z
        if np.linalg.norm(x) > 1e-6:
            break
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)
