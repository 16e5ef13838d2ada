"""The MuJoCo MJX plant: the "true" robot of each run, computed-torque control, 1 kHz steps.

The plant is the MJCF of :func:`~rssm_jax.io.to_mjcf` on MJX. Each run's true
parameters (a RobotModel drawn by ``sample_params``) enter through the batched model
fields ``body_mass``, ``body_ipos``, ``body_inertia`` (principal moments) and
``body_iquat`` of the link bodies and the payload body, and ``dof_armature`` where the
robot has rotor inertia; everything else is shared. The model's joint damping and
frictionloss are zeroed: the plant applies each run's own friction itself.

True friction is applied as a generalised force ``qfrc_applied = −(fv q̇ + fc tanh(q̇/ε))``:
the Coulomb sign is smoothed over ``ε`` (default 0.05 rad/s) because an explicit 1 kHz step
cannot integrate the discontinuous law on the light wrist links (τ = fc/ε·q̇ stiffness).
Control is computed torque on the nominal model, ``τ = rnea(nominal, q, q̇, q̈_ref + kd ė +
kp e)`` with the nominal friction in the same smoothed form (so a run whose true robot is
the nominal one tracks to the integrator's error), saturated at ±τ_max.

The plant has no joint-limit constraint: MuJoCo's constraint solver is disabled, as
contacts are, because its rows of the seven limits are never active and cost time only
(``benchmarks/plant.py``; figures in ``benchmarks/RESULTS.md``). A task's waypoints lie
inside the joint ranges, each segment between two is monotone (a quintic blend), and
stops and restarts move along the path, so only tracking error could reach a limit;
every run records how close it came (``RunMetrics.min_limit_margin``, rad, negative if
it left its range).

MJX's passive forces and the Euler step's implicit damping are disabled as well: with
the damping zeroed and no springs in the MJCF both are zero, but MJX would compute them
anyway, the implicit damping as a second factorisation of M in every step (MuJoCo C
skips it when no dof has damping).

A run carries only its :class:`State` from step to step, and each step starts MJX from
a blank ``mjx.Data`` holding it: carried whole, every quantity MJX computes (site frames,
body accelerations, the actuator forces…) would be a loop output that XLA must compute
and keep, though no later step reads it.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from rssm_jax.dynamics import friction, rnea
from rssm_jax.io import to_mjcf
from rssm_jax.robot import RobotModel

__all__ = ["PlantConfig", "Plant", "State", "make_plant", "run_fields", "control", "step",
           "init_state"]


# The MuJoCo stages the plant disables, each computing nothing it has (module docstring).
NO_CONSTRAINT = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
NO_PASSIVE = int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP | mujoco.mjtDisableBit.mjDSBL_SPRING
                 | mujoco.mjtDisableBit.mjDSBL_DAMPER)


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """dt (s) of MJX's Euler step; kp (1/s²), kd (1/s) of the computed-torque loop;
    saturate: clip the command at ±τ_max; friction_eps (rad/s) of the Coulomb smoothing."""

    dt: float = 0.001
    kp: float = 2500.0
    kd: float = 100.0
    saturate: bool = True
    friction_eps: float = 0.05

    def __post_init__(self):
        for f in ("dt", "kp", "kd", "friction_eps"):
            v = getattr(self, f)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"plant.{f} = {v!r}: need a finite value > 0")
        if self.dt > 0.01:
            raise ValueError(f"plant.dt = {self.dt!r}: need dt <= 0.01 s (1 kHz is the paper's)")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Plant:
    """The shared MJX model and the body ids that carry per-run parameters.

    model: mjx.Model of ``to_mjcf(nominal)``; blank: its ``mjx.make_data``, which every
    step fills with a run's state; links: (n,) body ids of link1..linkN; payload: the
    payload body id.
    """

    model: mjx.Model
    blank: mjx.Data
    links: tuple = dataclasses.field(metadata=dict(static=True))
    payload: int = dataclasses.field(metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class State:
    """What one run's plant carries from step to step (``mjx.Data``'s names): qpos (n,)
    rad, qvel (n,) rad/s, and qacc (n,) rad/s², the acceleration the last step integrated
    (zero at the start). Without activations, mocap bodies or constraints (no warm start)
    MuJoCo's state is (qpos, qvel)."""

    qpos: jax.Array
    qvel: jax.Array
    qacc: jax.Array


def make_plant(nominal: RobotModel, cfg: PlantConfig | None = None) -> Plant:
    cfg = PlantConfig() if cfg is None else cfg
    m = mujoco.MjModel.from_xml_string(to_mjcf(nominal, timestep=cfg.dt))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= NO_CONSTRAINT | NO_PASSIVE
    m.dof_damping[:] = 0.0  # friction is applied as qfrc_applied (module docstring)
    m.dof_frictionloss[:] = 0.0
    links = tuple(
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}") for i in range(nominal.n)
    )
    payload = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")
    # MJX would take jax.devices()[0], which another process of a job owns.
    device = jax.local_devices()[0]
    return Plant(mjx.put_model(m, device=device), mjx.make_data(m, device=device), links,
                 payload)


def _quat_from_rotmat(R):
    """Unit quaternion (w, x, y, z) of a proper rotation (3, 3), branch-free (Shepperd)."""
    t = jnp.trace(R)
    cands = jnp.stack(
        [
            jnp.array([1.0 + t, R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]),
            jnp.array(
                [R[2, 1] - R[1, 2], 1.0 + 2 * R[0, 0] - t, R[0, 1] + R[1, 0], R[0, 2] + R[2, 0]]
            ),
            jnp.array(
                [R[0, 2] - R[2, 0], R[0, 1] + R[1, 0], 1.0 + 2 * R[1, 1] - t, R[1, 2] + R[2, 1]]
            ),
            jnp.array(
                [R[1, 0] - R[0, 1], R[0, 2] + R[2, 0], R[1, 2] + R[2, 1], 1.0 + 2 * R[2, 2] - t]
            ),
        ]
    )
    k = jnp.argmax(jnp.array([t, R[0, 0], R[1, 1], R[2, 2]]))
    q = cands[k]
    return q / jnp.linalg.norm(q)


def _principal(inertia):
    """Principal moments (3,) and the quaternion of the principal axes of a (3, 3) inertia."""
    d, V = jnp.linalg.eigh(inertia)
    V = V * jnp.where(jnp.linalg.det(V) < 0, -1.0, 1.0)  # a proper rotation
    return jnp.maximum(d, 0.0), _quat_from_rotmat(V)


def run_fields(plant: Plant, robot: RobotModel) -> dict:
    """The batched model fields of one run's true robot (see module docstring)."""
    mx = plant.model
    links = jnp.array(plant.links)
    mass = mx.body_mass.at[links].set(robot.mass).at[plant.payload].set(robot.payload_mass)
    ipos = mx.body_ipos.at[links].set(robot.com).at[plant.payload].set(robot.payload_com)
    d, quat = jax.vmap(_principal)(robot.inertia)
    dp, qp = _principal(robot.payload_inertia)
    inertia = mx.body_inertia.at[links].set(d).at[plant.payload].set(dp)
    iquat = mx.body_iquat.at[links].set(quat).at[plant.payload].set(qp)
    fields = dict(body_mass=mass, body_ipos=ipos, body_inertia=inertia, body_iquat=iquat)
    if robot.armature is not None:  # the chain's hinges are the model's dofs 0..n-1
        fields["dof_armature"] = robot.armature
    return fields


def control(nominal: RobotModel, cfg: PlantConfig, q, qd, q_ref, qd_ref, qdd_ref):
    """Computed-torque command (n,) N m and the unsaturated demand (n,)."""
    qdd = qdd_ref + cfg.kd * (qd_ref - qd) + cfg.kp * (q_ref - q)
    tau = rnea(nominal, q, qd, qdd) - friction(nominal, qd) + friction_force(nominal, cfg, qd)
    sat = jnp.clip(tau, -nominal.tau_max, nominal.tau_max) if cfg.saturate else tau
    return sat, tau


def friction_force(robot: RobotModel, cfg: PlantConfig, qd):
    """fv q̇ + fc tanh(q̇ / ε) (n,) N m: the plant's smoothed joint friction."""
    return robot.fv * qd + robot.fc * jnp.tanh(qd / cfg.friction_eps)


def step(plant: Plant, fields: dict, true: RobotModel, cfg: PlantConfig, state: State, tau):
    """One MJX step of one run under command ``tau`` with its true friction: the next
    :class:`State` (MJX's clock and warm start are the blank data's, which nothing here
    reads)."""
    mx = plant.model.replace(**fields)
    d = plant.blank.replace(qpos=state.qpos, qvel=state.qvel, ctrl=tau,
                            qfrc_applied=-friction_force(true, cfg, state.qvel))
    d = mjx.step(mx, d)
    return State(d.qpos, d.qvel, d.qacc)


def init_state(plant: Plant, q0, qd0=None) -> State:
    """The state at rest (or at ``qd0``) in pose ``q0``, in the blank data's dtype."""
    dtype = plant.blank.qpos.dtype
    q0 = jnp.asarray(q0, dtype)
    qd0 = jnp.zeros_like(q0) if qd0 is None else jnp.asarray(qd0, dtype)
    return State(q0, qd0, jnp.zeros_like(q0))
