"""The 200 Hz supervisor: a committed stop survives checks before its switch time, and a
restart ramp is the solved shortest torque-feasible one."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax import supervisor as sv
from rssm_jax.geometry import tool_point
from rssm_jax.human import HumanConfig, human_capsules
from rssm_jax.robot import Uncertainty, panda, param_box
from rssm_jax.safety import SafetyConfig
from rssm_jax.stoptime import StopTimeConfig, restart_time
from rssm_jax.trajectory import TaskConfig, TimingState, joint_state, random_task

T_N = 2.0
STOP = StopTimeConfig(grid=8, samples=6, newton_iters=3)
FAR = HumanConfig(origin=(3.0, 0.0))


def _setup():
    robot = panda()
    box = param_box(robot, Uncertainty(payload_mass=(0.0, 0.5)))
    task = TaskConfig(n_waypoints=1, segment_time=2.0)
    path = random_task(jax.random.PRNGKey(7), robot, box, task)
    return robot, box, path


def _state(mode, law):
    s = sv.init_state(4, STOP.t_wc)
    return dataclasses.replace(s, mode=jnp.int32(mode), law=law, next_law=law)


def _check(state, t, robot, model, path, human, scfg, safety):
    tm = sv.reference_timing(state, t, scfg)
    q, qd, _ = joint_state(path, tm)
    return sv.check(state, jnp.float64(t), q, qd, model, robot, path, human, scfg, STOP, safety)


def test_stop_committed_before_its_switch_time_is_kept():
    robot, _, path = _setup()
    scfg = sv.SupervisorConfig(t_n=T_N)
    safety = SafetyConfig(t_r=0.012)  # longer than a 5 ms check: the switch is pending
    z = jnp.float64(0.0)
    nominal = sv.Law(jnp.int32(sv.NOMINAL_LAW), z, TimingState(z, z, z), z)
    st = _state(sv.MOVING, nominal)
    t = 1.0
    tool = np.asarray(tool_point(robot, joint_state(path, sv.law_timing(nominal, t, scfg))[0]))
    near = HumanConfig(speed=0.0, origin=(float(tool[0]) + 0.2, float(tool[1])))
    st = _check(st, t, robot, robot, path, human_capsules(near, t), scfg, safety)
    assert int(st.mode) == sv.STOPPING and int(st.next_law.kind) == sv.STOP_LAW
    np.testing.assert_allclose(float(st.switch_t), t + 0.012)
    t2 = t + 0.005
    st2 = _check(st, t2, robot, robot, path, human_capsules(near, t2), scfg, safety)
    assert int(st2.law.kind) == sv.NOMINAL_LAW  # still reacting
    assert int(st2.next_law.kind) == sv.STOP_LAW and float(st2.switch_t) == float(st.switch_t)
    t3 = t + 0.015
    st3 = _check(st2, t3, robot, robot, path, human_capsules(near, t3), scfg, safety)
    assert int(st3.law.kind) == sv.STOP_LAW
    np.testing.assert_allclose(float(st3.law.t0), t + 0.012)


def test_restart_ramp_is_the_solved_one():
    robot, box, path = _setup()
    scfg = sv.SupervisorConfig(t_n=T_N, t_ramp=0.02)  # short enough to need lengthening
    g0 = jnp.float64(0.5)
    z = jnp.float64(0.0)
    rest = sv.Law(jnp.int32(sv.STOP_LAW), z, TimingState(g0, z, z), jnp.float64(0.1))
    st = _state(sv.STOPPED, rest)
    t = 2.0
    st = _check(st, t, robot, box, path, human_capsules(FAR, t), scfg, SafetyConfig())
    assert int(st.mode) == sv.RESTARTING and int(st.next_law.kind) == sv.RESTART_LAW
    ref = restart_time(box, path, g0, T_N, scfg.t_ramp, STOP)
    assert bool(ref.feasible) and float(ref.ts) > scfg.t_ramp
    np.testing.assert_allclose(float(st.next_law.T), float(ref.ts), rtol=1e-12)
    # The ramp takes that long: RESTARTING until it is over, MOVING after.
    for k in range(1, 400):
        tk = t + 0.005 * k
        st = _check(st, tk, robot, box, path, human_capsules(FAR, tk), scfg, SafetyConfig())
        if int(st.mode) == sv.MOVING:
            break
    assert tk - t >= float(ref.ts) - 1e-9 and tk - t < float(ref.ts) + 0.005 + 1e-9


def test_a_run_the_human_keeps_stopped_solves_no_ramp():
    robot, box, path = _setup()
    scfg = sv.SupervisorConfig(t_n=T_N)
    safety = SafetyConfig()
    g0, z = jnp.float64(0.5), jnp.float64(0.0)
    rest = sv.Law(jnp.int32(sv.STOP_LAW), z, TimingState(g0, z, z), jnp.float64(0.1))
    st = _state(sv.STOPPED, rest)
    t = 2.0
    q = joint_state(path, sv.law_timing(rest, t, scfg))[0]
    tool = np.asarray(tool_point(robot, q))
    near = HumanConfig(speed=0.0, origin=(float(tool[0]) + 0.2, float(tool[1])))
    for human, clear in ((near, False), (FAR, True)):
        hum = human_capsules(human, t)
        assert bool(sv.restart_clear(st, q, robot, hum, scfg, STOP, safety)) is clear
        req = sv.solve_request(st, jnp.float64(t), q, robot, hum, scfg, STOP, safety)
        assert bool(req.clear) is clear
        assert bool(req.active) is clear  # the ramp is solved only if clear
    out = _check(st, t, robot, box, path, human_capsules(near, t), scfg, safety)
    assert int(out.mode) == sv.STOPPED and int(out.next_law.kind) == sv.STOP_LAW
