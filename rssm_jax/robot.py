"""Robot models: the Panda of the paper's Table A1, validated building, parameter boxes.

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
    "build_model",
    "from_mdh",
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
      armature: (n,) rotor inertia reflected to each joint (kg m², τ += armature q̈), or
        None for a chain without it (its programs are then those of the rigid links alone).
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
    armature: jax.Array | None = None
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
    armature: on each joint's rotor inertia (a robot without armature ignores it).
    payload_mass: (lo, hi) kg. payload_com: (3,) payload CoM in the flange frame (m).
    payload_radius_of_gyration: k (m); payload inertia m k² about its CoM (isotropic).
    A relative bound b gives the box x ± b|x| elementwise.
    """

    mass: float = 0.05
    com: float = 0.025
    inertia: float = 0.05
    friction: float = 0.10
    armature: float = 0.05
    payload_mass: tuple[float, float] = (0.0, 0.0)
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.05)
    payload_radius_of_gyration: float = 0.05

    def __post_init__(self):
        for f in ("mass", "com", "inertia", "friction", "armature"):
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
        return Uncertainty(mass=0.0, com=0.0, inertia=0.0, friction=0.0, armature=0.0)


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
    armature: Interval (n,) kg m², or None where the nominal robot has no armature.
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
    armature: Interval | None = None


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


def build_model(
    rot,
    pos,
    mass,
    com,
    inertia,
    fv,
    fc,
    tau_max,
    qd_max,
    q_lo,
    q_hi,
    flange_rot=None,
    flange_pos=None,
    tool_pos=(0.0, 0.0, 0.0),
    gravity=(0.0, 0.0, -9.81),
    armature=None,
    payload=None,
    name: str = "robot",
    joint_names=None,
) -> RobotModel:
    """A validated RobotModel from joint-frame transforms and link parameters (numpy-like).

    rot (n, 3, 3), pos (n, 3): joint frame i at q_i = 0 in frame i-1 (see RobotModel).
    inertia: (n, 3, 3) or (n, 6) as (Ixx, Ixy, Ixz, Iyy, Iyz, Izz) about the CoM.
    armature: (n,) kg m² or None; an all-zero armature is None (the same dynamics).
    payload: (mass, com (3,), inertia (3, 3)) in the flange frame, or None (no payload).
    joint_names: (n,) names used in the messages (default joint1..joint<n>).

    Raises ValueError naming the field and joint for a wrong shape, a non-finite value,
    a negative mass or friction, a limit <= 0, an empty joint range, or a link inertia
    that is not symmetric positive semi-definite with the triangle inequality.
    """
    rot = np.asarray(rot, dtype=float)
    if rot.ndim != 3 or rot.shape[1:] != (3, 3) or rot.shape[0] < 1:
        raise ValueError(f"rot: expected shape (n, 3, 3), got {rot.shape}")
    n = rot.shape[0]
    names = list(joint_names) if joint_names is not None else [f"joint{i + 1}" for i in range(n)]

    def at(mask):
        return [names[i] for i in np.flatnonzero(mask)]

    mass = _check_shape("mass", mass, (n,))
    if np.any(mass < 0):
        raise ValueError(f"mass: link masses must be >= 0 kg, got {at(mass < 0)}")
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
            f"inertia: the links of joints {at(~ok)} are not physically consistent "
            "(need positive semi-definite, principal moments obeying the triangle inequality)"
        )
    vals = {}
    for key, v in dict(fv=fv, fc=fc, tau_max=tau_max, qd_max=qd_max).items():
        v = _check_shape(key, v, (n,))
        bad = v <= 0 if key in ("tau_max", "qd_max") else v < 0
        if np.any(bad):
            raise ValueError(
                f"{key}: must be {'> 0' if 'max' in key else '>= 0'} at joints {at(bad)}, "
                f"got {v[bad].tolist()}"
            )
        vals[key] = v
    q_lo = _check_shape("q_lo", q_lo, (n,))
    q_hi = _check_shape("q_hi", q_hi, (n,))
    if np.any(q_lo > q_hi):
        raise ValueError(f"q_lo > q_hi at joints {at(q_lo > q_hi)}")
    if armature is not None:
        armature = _check_shape("armature", armature, (n,))
        if np.any(armature < 0):
            raise ValueError(f"armature: must be >= 0 kg m² at joints {at(armature < 0)}")
        armature = armature if np.any(armature) else None
    pm, pc, pI = (0.0, np.zeros(3), np.zeros((3, 3))) if payload is None else payload
    fR = np.eye(3) if flange_rot is None else flange_rot
    fp = np.zeros(3) if flange_pos is None else flange_pos
    host = dict(
        rot=rot,
        pos=_check_shape("pos", pos, (n, 3)),
        mass=mass,
        com=com,
        inertia=inertia,
        **vals,
        q_lo=q_lo,
        q_hi=q_hi,
        flange_rot=_check_shape("flange_rot", fR, (3, 3)),
        flange_pos=_check_shape("flange_pos", fp, (3,)),
        payload_mass=np.float64(pm),
        payload_com=_check_shape("payload_com", pc, (3,)),
        payload_inertia=_check_shape("payload_inertia", pI, (3, 3)),
        tool_pos=_check_shape("tool_pos", tool_pos, (3,)),
        gravity=_check_shape("gravity", gravity, (3,)),
        armature=armature,
    )
    # device_put, not jnp.asarray: no op to compile (on a GPU each would be a program).
    return RobotModel(**jax.device_put(host), name=name)


def from_mdh(mdh, *args, flange=None, **kw) -> RobotModel:
    """A RobotModel from modified DH rows (α_{i-1}, a_{i-1}, d_i, θ_i offset), n × 4.

    flange: an optional MDH row for the flange frame (no joint). The other arguments are
    :func:`build_model`'s after ``rot, pos`` (mass, com, inertia, fv, fc, tau_max,
    qd_max, q_lo, q_hi, and the keywords).
    """
    mdh = np.asarray(mdh, dtype=float)
    if mdh.ndim != 2 or mdh.shape[1] != 4 or mdh.shape[0] < 1:
        raise ValueError(f"mdh: expected shape (n, 4), got {mdh.shape}")
    Rs, ps = zip(*(_mdh_transform(*row) for row in mdh), strict=True)
    if flange is not None:
        kw["flange_rot"], kw["flange_pos"] = _mdh_transform(*np.asarray(flange, dtype=float))
    return build_model(np.stack(Rs), np.stack(ps), *args, **kw)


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
    ±unc.com, ±unc.inertia relative to nominal; fv and fc ±unc.friction; the armature
    ±unc.armature (kept >= 0); the payload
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
    arm = None
    if robot.armature is not None:
        arm = _rel_box(robot.armature, unc.armature)
        arm = Interval(jnp.maximum(arm.lo, 0.0), arm.hi)
    return ParamBox(robot, mass, com, inertia, fv, fc, pm, pc, k, pi, arm)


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
    with inertia m k² about its CoM; the armature uniform in its box. jit- and
    vmap-compatible.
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
    # A key of its own, so robots without armature draw exactly what they drew before.
    arm = None if box.armature is None else _uniform(jax.random.fold_in(key, 6), box.armature)
    return nom.replace(
        mass=mass,
        com=com,
        inertia=inertia,
        fv=_uniform(k_v, box.fv),
        fc=_uniform(k_f, box.fc),
        payload_mass=pm,
        payload_com=box.payload_com,
        payload_inertia=pm * box.payload_gyration**2 * jnp.eye(3),
        armature=arm,
    )
