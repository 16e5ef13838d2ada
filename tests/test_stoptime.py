"""The stop-time margin and solver (eq. 9-10): optimality against a dense scan,
monotonicity in the payload bound, the continuous certificate at 1 kHz, bad input."""

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

from rssm_jax.dynamics import rnea  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box, sample_params  # noqa: E402
from rssm_jax.stoptime import (  # noqa: E402
    StopTimeConfig,
    restart_margin,
    restart_time,
    stop_margin,
    stop_time,
)
from rssm_jax.trajectory import (  # noqa: E402
    TaskConfig,
    TimingState,
    joint_state,
    nominal_timing,
    random_task,
    restart_timing,
    stop_timing,
)

CFG = StopTimeConfig()
B = 12  # states per batch: one compile of the solver serves every test
# The certificate is the margin's, not the solver's: grid-only solves (newton_iters=0) keep
# the compile of this file's slowest test in half. benchmarks/stoptime.py checks the
# default (Newton) configuration the same way.
CONT = StopTimeConfig(mode="continuous", newton_iters=0)
N_TASKS = 3


def _solver(cfg):
    return jax.jit(
        jax.vmap(lambda m, p, s, tp: stop_time(m, p, s, tp, cfg), in_axes=(None, 0, 0, 0))
    )


def _scan(cfg):
    """m(T) (states, T) for a batch of states over a T grid (a loop over T, for compile)."""
    per_T = jax.vmap(lambda m, p, s, T: stop_margin(m, p, s, T, cfg), in_axes=(None, 0, 0, None))
    return jax.jit(lambda m, p, s, Ts: jax.lax.map(lambda T: per_T(m, p, s, T), Ts).T)


SOLVE = _solver(CFG)
SCAN = _scan(CFG)


@pytest.fixture(scope="module")
def robot():
    return panda()


def _box(robot, m_max):
    return param_box(robot, Uncertainty(payload_mass=(0.0, m_max)))


@pytest.fixture(scope="module")
def box(robot):
    return _box(robot, 1.0)


@pytest.fixture(scope="module")
def tasks(robot):
    # Tasks drawn under the widest box of the payload sweep below (``docs/design.md`` §4).
    wide = _box(robot, 1.5)
    cfg = TaskConfig()
    return [random_task(jax.random.PRNGKey(100 + i), robot, wide, cfg) for i in range(N_TASKS)]


def _states(tasks, n, seed):
    """n (path, state) pairs: nominal states at random times, every 4th mid-restart."""
    rng = np.random.default_rng(seed)
    paths, states = [], []
    for i in range(n):
        p = tasks[i % len(tasks)]
        t_n = float(p.duration)
        if i % 4 == 3:
            st = restart_timing(rng.uniform(0, 0.9), rng.uniform(0.05, 0.45), t_n, 0.5)
        else:
            st = nominal_timing(rng.uniform(0.0, t_n), t_n)
        paths.append(p)
        states.append(st)
    stack = lambda xs: jax.tree_util.tree_map(lambda *a: jnp.stack(a), *xs)
    return stack(paths), stack(states)


@pytest.fixture(scope="module")
def batch(tasks):
    return _states(tasks, B, seed=5)


@pytest.fixture(scope="module")
def solved(box, batch):
    paths, states = batch
    tp = jnp.full(states.gamma.shape, CFG.t_wc)
    return SOLVE(box, paths, states, tp)


def test_solution_feasible_and_near_dense_scan_optimum(box, batch, solved):
    paths, states = batch
    Ts = jnp.arange(CFG.t_min, CFG.t_wc + 1e-12, 0.25e-3)
    m = np.asarray(SCAN(box, paths, states, Ts))
    res = solved
    # The reported margin is the margin at the returned T, on the feasible side.
    m_ts = np.asarray(jax.vmap(lambda p, s, t: stop_margin(box, p, s, t, CFG))(
        paths, states, res.ts))
    np.testing.assert_allclose(m_ts, res.margin, rtol=0, atol=1e-12)
    gaps = []
    for i in range(m.shape[0]):
        feas = m[i] <= 0
        if feas.any():
            t_scan = float(Ts[np.argmax(feas)])
            assert bool(res.feasible[i]), i
            assert m_ts[i] <= 0.0
            gaps.append(float(res.ts[i]) - t_scan)
        elif bool(res.feasible[i]):
            assert m_ts[i] <= 0.0  # feasible between the scan's points: allowed
    gaps = np.asarray(gaps)
    assert len(gaps) >= 8
    assert np.all(np.abs(gaps) <= 0.5e-3), gaps
    # A stop starting at rest on a waypoint is trivially short: the grid's t_min.
    assert np.any(np.asarray(res.ts) > CFG.t_min)


def test_restart_ramp_is_shortest_feasible(box, tasks):
    """The solved restart ramp is feasible and within a scan step (+ the scaled tol) of
    the shortest feasible ramp of a dense scan; an aggressive t_ramp_min (10 ms) makes
    most ramps longer than it."""
    t_min_ramp, step = 0.01, 2.5e-3
    rng = np.random.default_rng(3)
    paths = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *[tasks[i % N_TASKS] for i in range(B)])
    g0 = jnp.asarray(rng.uniform(0.0, 0.95, B))
    t_n = float(tasks[0].duration)
    res = jax.jit(jax.vmap(lambda p, g: restart_time(box, p, g, t_n, t_min_ramp, CFG)))(paths, g0)
    Ts = jnp.arange(t_min_ramp, 1.0, step)
    per_T = jax.vmap(lambda p, g, T: restart_margin(box, p, g, T, t_n, CFG), in_axes=(0, 0, None))
    m = np.asarray(jax.jit(lambda Ts: jax.lax.map(lambda T: per_T(paths, g0, T), Ts).T)(Ts))
    m_ts = np.asarray(jax.vmap(lambda p, g, T: restart_margin(box, p, g, T, t_n, CFG))(
        paths, g0, res.ts))
    longer = 0
    for i in range(B):
        feas = m[i] <= 0
        assert feas.any() and bool(res.feasible[i]), i
        assert m_ts[i] <= 0.0, i
        t_scan = float(Ts[np.argmax(feas)])
        assert float(res.ts[i]) >= t_min_ramp
        assert float(res.ts[i]) - t_scan <= step + CFG.tol * t_min_ramp / CFG.t_min, i
        longer += float(res.ts[i]) > t_min_ramp + 1e-9
    assert longer >= B // 2


def test_stop_time_monotone_in_payload_bound(robot, tasks):
    paths, states = _states(tasks, B, seed=11)
    tp = jnp.full(states.gamma.shape, CFG.t_wc)
    ts = []
    for m_max in (0.0, 0.5, 1.0, 1.5):
        res = SOLVE(_box(robot, m_max), paths, states, tp)
        ts.append(np.where(np.asarray(res.feasible), np.asarray(res.ts), np.inf))
    ts = np.asarray(ts)
    assert np.all(np.diff(ts, axis=0) >= 0.0), ts
    assert np.any(np.diff(ts, axis=0) > 1e-3)  # and the payload does matter


def test_nominal_model_case2(robot, box, batch, solved):
    """The nominal robot (no payload) lies in the box: its stops are no longer."""
    paths, states = batch
    tp = jnp.full(states.gamma.shape, CFG.t_wc)
    res = _solver(CFG)(robot, paths, states, tp)
    assert np.all(np.asarray(res.feasible))
    assert np.all(np.asarray(res.margin) <= 0.0)
    both = np.asarray(solved.feasible)
    assert np.all(np.asarray(res.ts)[both] <= np.asarray(solved.ts)[both] + CFG.tol)
    assert np.any(np.asarray(res.ts)[both] < np.asarray(solved.ts)[both] - 1e-3)


def test_continuous_certificate_holds_at_1khz(robot, box, tasks):
    """Stops certified in continuous mode keep every sampled robot inside τ_max at 1 kHz.

    1000 robots x 6 states here (the benchmark runs 100 states with the default config).
    """
    paths, states = _states(tasks, 6, seed=23)
    tp = jnp.full(states.gamma.shape, CFG.t_wc)
    res = _solver(CONT)(box, paths, states, tp)
    feas = np.asarray(res.feasible)
    assert feas.sum() >= 4
    robots = jax.vmap(lambda k: sample_params(k, box))(jax.random.split(jax.random.PRNGKey(0),
                                                                       1000))
    ts = np.asarray(res.ts)
    n_pts = int(np.floor(ts[feas].max() / 1e-3)) + 2
    torques = jax.jit(jax.vmap(jax.vmap(rnea, in_axes=(None, 0, 0, 0)),
                               in_axes=(0, None, None, None)))
    worst = []
    for i in np.nonzero(feas)[0]:
        p = jax.tree_util.tree_map(lambda x, i=i: x[i], paths)
        s = jax.tree_util.tree_map(lambda x, i=i: x[i], states)
        taus = np.minimum(np.arange(n_pts) * 1e-3, ts[i])  # 1 kHz, then the end (repeated)
        q, qd, qdd = jax.vmap(lambda t, p=p, s=s, i=i: joint_state(p, stop_timing(s, ts[i], t)))(
            jnp.asarray(taus))
        tau = torques(robots, q, qd, qdd)
        worst.append(float(np.max(np.abs(np.asarray(tau)) / np.asarray(robot.tau_max))))
    assert max(worst) <= 1.0, worst
    # The certificate is not vacuous: some stop uses most of a joint's torque.
    assert max(worst) > 0.5, worst


def test_w1_keeps_previous_stop_time(box, batch, solved):
    """With w1 > w0 a feasible T_prev above the optimum is kept (eq. 9's hysteresis)."""
    paths, states = batch
    feas = np.asarray(solved.feasible) & (np.asarray(solved.ts) < 0.3)
    tp = jnp.where(jnp.asarray(feas), jnp.minimum(1.3 * solved.ts, CFG.t_wc), CFG.t_wc)
    cfg = StopTimeConfig(w0=1.0, w1=2.0)
    res = _solver(cfg)(box, paths, states, tp)
    m_tp = np.asarray(jax.vmap(lambda p, s, t: stop_margin(box, p, s, t, cfg))(paths, states, tp))
    keep = feas & (m_tp <= 0)
    assert keep.sum() >= 3
    np.testing.assert_array_equal(np.asarray(res.ts)[keep], np.asarray(tp)[keep])
    # Default weights: the optimum does not stick to T_prev.
    res0 = SOLVE(box, paths, states, tp)
    assert np.all(np.asarray(res0.ts)[keep] < np.asarray(tp)[keep])


def test_margin_derivative(box, tasks):
    p = tasks[0]
    st = nominal_timing(3.1, p.duration)
    f = jax.jit(lambda T: stop_margin(box, p, st, T, CFG))
    g = jax.jit(jax.grad(lambda T: stop_margin(box, p, st, T, CFG)))
    for T in (0.02, 0.05, 0.1, 0.3):
        h = 1e-6 * T
        fd = (f(T + h) - f(T - h)) / (2 * h)
        np.testing.assert_allclose(g(T), fd, rtol=1e-4, atol=1e-8)


def test_bad_input_eager_errors(box, tasks):
    p = tasks[0]
    st = nominal_timing(2.0, p.duration)
    with pytest.raises(ValueError, match="T = 0.0"):
        stop_margin(box, p, st, 0.0, CFG)
    with pytest.raises(ValueError, match="T = -0.1"):
        stop_margin(box, p, st, -0.1, CFG)
    with pytest.raises(ValueError, match="ts_prev"):
        stop_time(box, p, st, 0.7, CFG)
    with pytest.raises(ValueError, match="ts_prev"):
        stop_time(box, p, st, 0.001, CFG)
    with pytest.raises(ValueError, match="outside the path's range"):
        stop_time(box, p, TimingState(jnp.asarray(1.2), st.gamma_dot, st.gamma_ddot), 0.5, CFG)
    with pytest.raises(ValueError, match="not finite"):
        stop_time(box, p, TimingState(st.gamma, jnp.asarray(np.nan), st.gamma_ddot), 0.5, CFG)
    with pytest.raises(ValueError, match="gamma_dot"):
        stop_time(box, p, TimingState(st.gamma, jnp.asarray(-0.1), st.gamma_ddot), 0.5, CFG)
    with pytest.raises(ValueError, match="not finite"):
        stop_time(box, p, st, float("nan"), CFG)
    with pytest.raises(TypeError, match="ParamBox or a RobotModel"):
        stop_time("panda", p, st, 0.5, CFG)
    with pytest.raises(ValueError, match="t_min < t_wc"):
        StopTimeConfig(t_min=0.6)
    with pytest.raises(ValueError, match="mode"):
        StopTimeConfig(mode="dense")


def test_bad_input_under_jit_is_nan_free_infeasible(box, tasks):
    paths, states = _states(tasks, B, seed=3)
    g = np.asarray(states.gamma).copy()
    gd = np.asarray(states.gamma_dot).copy()
    tp = np.full(12, 0.5)
    g[0] = 1.5  # γ outside [0, 1]
    gd[1] = np.nan  # non-finite
    tp[2] = 0.7  # T_prev above t_wc
    tp[3] = np.inf
    gd[4] = -1.0  # moving backwards
    bad = TimingState(jnp.asarray(g), jnp.asarray(gd), states.gamma_ddot)
    res = SOLVE(box, paths, bad, jnp.asarray(tp))
    for x in (res.ts, res.margin, res.iters):
        assert not np.any(np.isnan(np.asarray(x)))
    np.testing.assert_array_equal(np.asarray(res.feasible)[:5], False)
    np.testing.assert_array_equal(np.asarray(res.ts)[:5], CFG.t_wc)
    assert np.all(np.isinf(np.asarray(res.margin)[:5]))
    assert np.all(np.isfinite(np.asarray(res.margin)[5:]))  # good lanes are unaffected
    m = jax.jit(lambda T: stop_margin(box, jax.tree_util.tree_map(lambda x: x[5], paths),
                                      jax.tree_util.tree_map(lambda x: x[5], states), T, CFG))
    assert np.isinf(float(m(-1.0))) and np.isinf(float(m(jnp.nan)))
