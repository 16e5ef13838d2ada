"""The 200 Hz supervisor: MOVING → STOPPING → STOPPED → RESTARTING → MOVING (docs/design.md §6).

The reference motion follows a timing *law* γ(t) (:class:`Law`): the nominal law, the
restart law (a quintic ramp of γ̇ then nominal) or the stop law of eq. 3 from the state at
t* = t0 + t_r. A check at t0 (:func:`check`):

* MOVING / RESTARTING: predicts the timing at t* along the law in force, solves the stop
  time T (eq. 9-10; T_prev carried between checks, t_wc at the first), computes the zone
  radii r_SZ,k (eq. 2) and, if any zone meets a human capsule (d_kh < r_SZ,k + r_h),
  commits the stop law from t* (the robot keeps its law during the reaction time t_r).
  An infeasible solve is handled conservatively: T = t_wc for the radii and the stop.
* STOPPING: once the stop is over (t ≥ t* + T), STOPPED.
* STOPPED: restarts when every zone of the robot at rest, radius r_v + v_h (t_r + T) + ξ
  with T the stop time from rest (the zone the robot has the moment it restarts), clears
  every human capsule by ``hysteresis``, and a torque-feasible restart ramp exists: its
  duration is solved at this check (:func:`~rssm_jax.stoptime.restart_time`, at least
  ``t_ramp``), because a fixed ramp from a pose near the gravity limit can demand more
  than τ_max. The same batched solve serves the runs that move (a stop) and those that
  wait and are clear (a restart; a run the human keeps stopped solves nothing).
* A run starts STOPPED at γ = 0 and starts its task, on the nominal law, at the first
  check that clears (a robot must not start inside a human's zone).
* RESTARTING: labelled MOVING again when the ramp is over.
* The task is DONE when γ reaches 1 (T-TIME).

All functions are single-run and vmap-compatible; laws switch by ``jnp.where`` selects.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from rssm_jax import safety, stoptime
from rssm_jax._util import select
from rssm_jax.geometry import Capsule
from rssm_jax.trajectory import Path, TimingState, restart_timing, stop_timing

__all__ = [
    "MOVING",
    "STOPPING",
    "STOPPED",
    "RESTARTING",
    "DONE",
    "NOMINAL_LAW",
    "RESTART_LAW",
    "STOP_LAW",
    "Law",
    "SupervisorConfig",
    "SupervisorState",
    "init_state",
    "SolveRequest",
    "solve_request",
    "restart_clear",
    "law_timing",
    "reference_timing",
    "check",
]

MOVING, STOPPING, STOPPED, RESTARTING, DONE = 0, 1, 2, 3, 4
NOMINAL_LAW, RESTART_LAW, STOP_LAW = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class SupervisorConfig:
    """t_ramp (s): the shortest restart ramp (the solve searches [t_ramp, t_ramp t_wc /
    t_min]); hysteresis (m) of the restart clearance; t_n (s) the nominal duration of the
    task."""

    t_ramp: float = 0.5
    hysteresis: float = 0.05
    t_n: float = 10.0

    def __post_init__(self):
        if not self.t_ramp > 0:
            raise ValueError(f"safety.restart_time = {self.t_ramp!r}: need > 0 s")
        if not self.hysteresis >= 0:
            raise ValueError(f"safety.restart_hysteresis = {self.hysteresis!r}: need >= 0 m")
        if not self.t_n > 0:
            raise ValueError(f"t_n = {self.t_n!r}: need > 0 s")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Law:
    """A timing law: kind () int (NOMINAL/RESTART/STOP), t0 () s its start, state0 the
    timing at t0, T () s the stop time (STOP) or the ramp's duration (RESTART)."""

    kind: jax.Array
    t0: jax.Array
    state0: TimingState
    T: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SupervisorState:
    """One run's supervisor: mode (); law in force; next_law, taking over at switch_t (s);
    ts_prev (s); ts and radii (K,) of the last check; and the metrics accumulated at
    checks: n_moving checks, sum_ts (s), sum_radii (K,) m, n_stops, n_infeasible,
    t_done (s, +inf until DONE)."""

    mode: jax.Array
    law: Law
    next_law: Law
    switch_t: jax.Array
    ts_prev: jax.Array
    ts: jax.Array
    radii: jax.Array
    n_moving: jax.Array
    sum_ts: jax.Array
    sum_radii: jax.Array
    n_stops: jax.Array
    n_infeasible: jax.Array
    t_done: jax.Array


def init_state(n_zones: int, t_wc: float, dtype=jnp.float64) -> SupervisorState:
    z = jnp.zeros((), dtype)
    # At rest at γ = 0: a stop law from rest holds the start pose until the first clear check.
    law = Law(jnp.int32(STOP_LAW), z, TimingState(z, z, z), jnp.ones((), dtype))
    return SupervisorState(
        mode=jnp.int32(STOPPED),
        law=law,
        next_law=law,
        switch_t=z,
        ts_prev=jnp.asarray(t_wc, dtype),
        ts=jnp.asarray(t_wc, dtype),
        radii=jnp.zeros(n_zones, dtype),
        n_moving=jnp.int32(0),
        sum_ts=z,
        sum_radii=jnp.zeros(n_zones, dtype),
        n_stops=jnp.int32(0),
        n_infeasible=jnp.int32(0),
        t_done=jnp.asarray(jnp.inf, dtype),
    )


def law_timing(law: Law, t, cfg: SupervisorConfig) -> TimingState:
    """The timing (γ, γ̇, γ̈) of ``law`` at time t (s); γ is held at 1 at the end."""
    dt = t - law.t0
    g0 = law.state0.gamma
    g = jnp.minimum(g0 + jnp.maximum(dt, 0.0) / cfg.t_n, 1.0)
    nominal = TimingState(
        g, jnp.where(g < 1.0, 1.0 / cfg.t_n, 0.0).astype(g.dtype), jnp.zeros_like(g)
    )
    T = jnp.where(law.T > 0, law.T, 1.0)
    restart = restart_timing(g0, dt, cfg.t_n, T)
    stop = stop_timing(law.state0, T, dt)
    stop = TimingState(jnp.minimum(stop.gamma, 1.0), stop.gamma_dot, stop.gamma_ddot)
    out = select(law.kind == RESTART_LAW, restart, nominal)
    return select(law.kind == STOP_LAW, stop, out)


# Times come from integer step counts; a switch at t* = t0 + t_r must not slip a step
# because k dt and t0 + t_r differ in the last bit.
_T_EPS = 1e-9


def reference_timing(state: SupervisorState, t, cfg: SupervisorConfig) -> TimingState:
    """The timing the reference follows at t: next_law from switch_t on."""
    return law_timing(select(t >= state.switch_t - _T_EPS, state.next_law, state.law), t, cfg)


def _rest_stop_time(ts_prev, cfg: stoptime.StopTimeConfig):
    """The stop time from rest: every T gives the same (resting) torques, so where the
    restart ramp is feasible (its first sample is this rest) eq. 9's optimum over the
    solver's candidates is t_min or T_prev."""
    obj = lambda T: stoptime.stop_objective(T, ts_prev, cfg)
    return jnp.where(obj(cfg.t_min) <= obj(ts_prev), cfg.t_min, ts_prev)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SolveRequest:
    """A check's stop-time problem at time t: ``law`` in force (``switched``: the pending
    law took over), ``moving`` and ``waiting`` (STOPPED) bool (), ``clear`` () bool
    (:func:`restart_clear`), t* = t + t_r (s) and the timing there (``s_star``) and at t
    (``here``), the transition to solve ``tr`` (a stop from t* while moving, the restart
    ramp from here when stopped) and ``ts_prev`` (s)."""

    law: Law
    switched: jax.Array
    moving: jax.Array
    waiting: jax.Array
    clear: jax.Array
    t_star: jax.Array
    s_star: TimingState
    here: TimingState
    tr: stoptime.Transition
    ts_prev: jax.Array

    @property
    def active(self) -> jax.Array:
        """Whether the lane needs the solve: a moving run, or a waiting one that is clear
        to restart. STOPPING and DONE runs, and waiting runs the human keeps stopped, use
        none: they keep no batched search looping."""
        return self.moving | (self.waiting & self.clear)


def solve_request(state: SupervisorState, t, q, nominal, human: Capsule,
                  scfg: SupervisorConfig, stcfg: stoptime.StopTimeConfig,
                  safety_cfg: safety.SafetyConfig) -> SolveRequest:
    """The stop-time problem of :func:`check` at time t (s), the robot at ``q`` (n,) and
    the human capsules (H,) there; one solve per run."""
    # The law in force now; a switch still pending (t_r longer than a check) stays pending.
    switched = t >= state.switch_t - _T_EPS
    law = select(switched, state.next_law, state.law)
    mode = state.mode
    moving = (mode == MOVING) | (mode == RESTARTING)
    waiting = mode == STOPPED

    t_star = t + safety_cfg.t_r
    s_star = law_timing(law, t_star, scfg)
    here = law_timing(law, t, scfg)
    stop_tr = stoptime.stop_transition(s_star)
    ramp_tr = stoptime.restart_transition(here.gamma, scfg.t_n, scfg.t_ramp, stcfg)
    tr = select(waiting, ramp_tr, stop_tr)
    ts_prev = jnp.where(waiting, stcfg.t_min, state.ts_prev)
    clear = restart_clear(state, q, nominal, human, scfg, stcfg, safety_cfg)
    return SolveRequest(law, switched, moving, waiting, clear, t_star, s_star, here, tr,
                        ts_prev)


def restart_clear(state: SupervisorState, q, nominal, human: Capsule, scfg: SupervisorConfig,
                  stcfg: stoptime.StopTimeConfig, safety_cfg: safety.SafetyConfig) -> jax.Array:
    """() bool: every zone of the robot at rest at ``q`` (n,), radius r_v + v_h (t_r + T)
    + ξ with T the stop time from rest, clears every human capsule (H,) by the
    hysteresis: what a STOPPED run needs, with a feasible ramp, to restart."""
    rest = safety.rest_radii(safety_cfg, _rest_stop_time(state.ts_prev, stcfg))
    return ~safety.danger(nominal, safety_cfg, q, rest + scfg.hysteresis, human)


def check(
    state: SupervisorState,
    t,
    q,
    qd,
    model,
    nominal,
    path: Path,
    human: Capsule,
    scfg: SupervisorConfig,
    stcfg: stoptime.StopTimeConfig,
    safety_cfg: safety.SafetyConfig,
) -> SupervisorState:
    """One 200 Hz check at time t (s) with the measured q, q̇ (n,) and the human (H,).

    model: the planning model of the stop-time solver (ParamBox: IA-RNEA, RobotModel:
    nominal); nominal: the RobotModel whose kinematics give the zones.
    """
    req = solve_request(state, t, q, nominal, human, scfg, stcfg, safety_cfg)
    law, switched, moving, waiting = req.law, req.switched, req.moving, req.waiting
    clear, t_star, s_star, here = req.clear, req.t_star, req.s_star, req.here
    state = dataclasses.replace(state, law=law)
    mode = state.mode
    res = stoptime.transition_time(model, path, req.tr, req.ts_prev, stcfg, active=req.active)
    T = jnp.where(res.feasible, res.ts, stcfg.t_wc)
    radii = safety.zone_radii(nominal, safety_cfg, q, qd, T, (path, s_star), human)
    dang = safety.danger(nominal, safety_cfg, q, radii, human)

    # MOVING / RESTARTING: metrics, then a stop if in danger.
    stop_now = moving & dang
    stop_law = Law(jnp.int32(STOP_LAW), t_star, s_star, T)
    pending = ~switched & ~stop_now
    new = dataclasses.replace(
        state,
        ts=jnp.where(moving, T, state.ts),
        radii=jnp.where(moving, radii, state.radii),
        ts_prev=jnp.where(moving, T, state.ts_prev),
        n_moving=state.n_moving + moving.astype(jnp.int32),
        sum_ts=state.sum_ts + jnp.where(moving, T, 0.0),
        sum_radii=state.sum_radii + jnp.where(moving, radii, 0.0),
        n_stops=state.n_stops + stop_now.astype(jnp.int32),
        n_infeasible=state.n_infeasible + (moving & ~res.feasible).astype(jnp.int32),
        next_law=select(stop_now, stop_law, select(pending, state.next_law, law)),
        switch_t=jnp.where(stop_now, t_star, jnp.where(pending, state.switch_t, t)),
    )
    g_now = here.gamma
    mode_new = jnp.where(stop_now, STOPPING, mode)
    # RESTARTING → MOVING once the ramp is over.
    ramp_over = (law.kind == RESTART_LAW) & (t - law.t0 >= law.T - _T_EPS)
    mode_new = jnp.where((mode == RESTARTING) & ~stop_now & ramp_over, MOVING, mode_new)
    # STOPPING → STOPPED at the end of the stop.
    stop_over = (law.kind == STOP_LAW) & (t >= law.t0 + law.T - _T_EPS)
    mode_new = jnp.where((mode == STOPPING) & stop_over, STOPPED, mode_new)
    # STOPPED → RESTARTING when the zones at rest clear the human by the hysteresis and
    # the ramp is feasible; at γ = 0 (the start) the task begins on the nominal law.
    restart = waiting & clear & res.feasible
    at_start = here.gamma <= 0.0
    tt = jnp.asarray(t, t.dtype)
    restart_law = select(
        at_start,
        Law(jnp.int32(NOMINAL_LAW), tt, here, jnp.zeros_like(tt)),
        Law(jnp.int32(RESTART_LAW), tt, here, res.ts),
    )
    new = dataclasses.replace(
        new,
        next_law=select(restart, restart_law, new.next_law),
        switch_t=jnp.where(restart, t, new.switch_t),
    )
    mode_new = jnp.where(restart, jnp.where(at_start, MOVING, RESTARTING), mode_new)
    # DONE when the task's end is reached while moving (T-TIME).
    finished = moving & ~stop_now & (g_now >= 1.0)
    mode_new = jnp.where(finished | (mode == DONE), DONE, mode_new)
    t_done = jnp.where(finished & (mode != DONE), t, state.t_done)
    return dataclasses.replace(new, mode=mode_new.astype(jnp.int32), t_done=t_done)
