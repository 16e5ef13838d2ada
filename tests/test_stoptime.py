"""The stop-time margin and solver (eq. 9-10): optimality against a dense scan,
monotonicity in the payload bound, the continuous certificate at 1 kHz, bad input."""

import dataclasses

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

from rssm_jax import stoptime as st  # noqa: E402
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


# -- the screened search's phases, one at a time, on a hand-built lane ------------------
# A 4-point grid with 3 samples and one screen sample per point: the screen's pairs are
# g0, g1, g2 at sample 1 and g0 at sample 0, two passes of K = 3. The lane stops from
# constant speed, so the reversal condition (−1) never binds.
PH = StopTimeConfig(grid=4, samples=3, screen=1, newton_iters=2)
PH_TR = st.stop_transition(TimingState(jnp.asarray(0.5), jnp.asarray(1.0), jnp.asarray(0.0)))


def _plan(ts_prev=PH.t_wc):
    return st._Plan.create(PH, PH_TR, jnp.asarray(ts_prev))


def _searching(plan, open_):
    """A lane whose screen left ``open_`` open, about to test its lowest open point."""
    c = st._Search.create(PH, plan, True)
    open_ = jnp.asarray(open_)
    return dataclasses.replace(c, phase=jnp.asarray(st._SEARCH, jnp.int32), it=jnp.asarray(2),
                               open=open_, i=st._next_open(open_, 0))


def test_screen_pairs_and_passes():
    plan = _plan()
    Tg = np.asarray(PH.grid_points())
    np.testing.assert_array_equal(plan.xs, [[Tg[0], Tg[1], Tg[2]], [Tg[0], Tg[0], Tg[0]]])
    np.testing.assert_array_equal(plan.ks, [[1, 1, 1], [0, 0, 0]])
    c = st._Search.create(PH, plan, True)
    assert int(c.phase) == st._SCREEN
    assert int(st._Search.create(PH, plan, False).phase) == st._DONE
    # Pass 1 screens g0 out (ratio 1.5 > 1); the screen goes on to its second pass.
    c = st._screen(PH, plan, c, jnp.array([1.5, 0.9, 1.0]))
    assert int(c.phase) == st._SCREEN and int(c.it) == 1
    # Pass 2 (the law's start, ratio 0.2) proves nothing more: the search starts at g1.
    c = st._screen(PH, plan, c, jnp.array([0.2, 0.2, 0.2]))
    assert int(c.phase) == st._SEARCH
    np.testing.assert_array_equal(c.open, [False, True, True, True])
    assert int(c.i) == 1


def test_screen_proving_every_point_infeasible_goes_to_t_wc():
    plan = _plan()
    c = st._screen(PH, plan, st._Search.create(PH, plan, True), jnp.array([2.0, 2.0, 2.0]))
    # The law's start exceeds the limits: no stop of any T is feasible, t_wc included.
    c = st._screen(PH, plan, c, jnp.array([1.1, 1.1, 1.1]))
    np.testing.assert_array_equal(c.open, [False] * 4)
    assert int(c.i) == PH.grid
    assert int(c.phase) == st._NEIGHBOUR  # t_wc's full margin is the one reported
    x, _, _ = st._point(PH, plan, c)
    np.testing.assert_array_equal(x, jnp.full(3, PH.t_wc))


def test_search_stops_at_first_feasible_point():
    plan = _plan()
    Tg = plan.grid
    c = _searching(plan, [True, False, True, True])
    np.testing.assert_array_equal(st._point(PH, plan, c)[2], Tg[0])
    c = st._search(PH, plan, c, jnp.asarray(0.3))  # g0 infeasible: skip the closed g1
    assert int(c.phase) == st._SEARCH and int(c.i) == 2 and not bool(c.found)
    np.testing.assert_array_equal(st._point(PH, plan, c)[2], Tg[2])
    c = st._search(PH, plan, c, jnp.asarray(-0.1))
    assert bool(c.found) and int(c.j) == 2 and float(c.m_j) == -0.1
    # g1 was screened out, so the bracket's lower end is evaluated next.
    assert int(c.phase) == st._NEIGHBOUR
    np.testing.assert_array_equal(st._point(PH, plan, c)[2], Tg[1])


def test_search_with_tested_neighbour_goes_to_newton():
    plan = _plan()
    c = _searching(plan, [True, True, True, True])
    c = st._search(PH, plan, c, jnp.asarray(0.4))
    c = st._search(PH, plan, c, jnp.asarray(-0.2))
    # g0's margin is known from the search; T_prev = t_wc cannot win: straight to Newton.
    assert int(c.phase) == st._NEWTON
    assert float(c.m_a) == 0.4 and float(c.m_j) == -0.2
    np.testing.assert_array_equal([c.newton.t_inf, c.newton.t_fea], plan.grid[:2])
    assert plan.grid[0] < float(c.newton.t) < plan.grid[1]


def test_neighbour_then_prev_then_newton():
    plan = _plan(ts_prev=PH.t_min)  # T_prev below g1: its margin is needed
    c = _searching(plan, [False, True, True, True])
    c = st._search(PH, plan, c, jnp.asarray(-0.2))
    assert int(c.phase) == st._NEIGHBOUR
    c = st._neighbour(PH, plan, c, jnp.asarray(0.4))
    assert float(c.m_a) == 0.4 and int(c.phase) == st._PREV
    np.testing.assert_array_equal(st._point(PH, plan, c)[2], PH.t_min)
    c = st._prev(PH, plan, c, jnp.asarray(0.05))
    assert float(c.m_prev) == 0.05 and int(c.phase) == st._NEWTON
    # Newton starts from the chord through (g0, 0.4) and (g1, −0.2).
    start = st._newton_start(PH, plan.grid[0], plan.grid[1], 0.4, -0.2)
    np.testing.assert_array_equal(c.newton.t, start.t)


def test_newton_phase_converges_on_a_margin_linear_in_inverse_time():
    plan = _plan()
    Tg = plan.grid
    t_star = float(0.4 * Tg[1] + 0.6 * Tg[2])
    k = 0.01  # m(T) = k (1/T − 1/T*): the chord in 1/T lands on the root exactly

    def margin(t):
        return k * (1.0 / t - 1.0 / t_star)

    c = _searching(plan, [True, True, True, True])
    c = dataclasses.replace(c, i=jnp.asarray(1))
    c = st._search(PH, plan, c, margin(Tg[1]))
    c = st._search(PH, plan, c, margin(Tg[2]))
    assert int(c.phase) == st._NEWTON
    c = st._newton(PH, plan, c, margin(c.newton.t))
    assert int(c.phase) == st._DONE and bool(c.newton.done) and int(c.newton.n) == 1
    assert t_star < float(c.newton.t_fea) <= t_star + PH.tol
    assert float(c.newton.m_fea) <= 0.0


def test_newton_phase_stops_after_its_evaluations():
    plan = _plan()
    c = _searching(plan, [True, True, True, True])
    c = st._search(PH, plan, c, jnp.asarray(0.5))
    c = st._search(PH, plan, c, jnp.asarray(-0.5))
    t0 = c.newton.t
    # An infeasible point: the bracket shrinks to it, and the next point lies inside.
    c = st._newton(PH, plan, c, jnp.asarray(0.3))
    assert int(c.phase) == st._NEWTON and float(c.newton.t_inf) == float(t0)
    assert float(t0) < float(c.newton.t) < float(plan.grid[1])
    c = st._newton(PH, plan, c, jnp.asarray(0.3))
    assert int(c.newton.n) == PH.newton_iters and int(c.phase) == st._DONE
    np.testing.assert_array_equal(c.newton.t_fea, plan.grid[1])


def test_rounding_is_a_config_field(box, tasks):
    path = tasks[0]
    t_n = float(path.duration)
    state = nominal_timing(0.4 * t_n, t_n)
    on = float(stop_margin(box, path, state, 0.05, CFG))
    off = float(stop_margin(box, path, state, 0.05, dataclasses.replace(CFG, rounding=False)))
    # The rounded torque enclosure is wider, by rounding error only.
    assert off < on < off + 1e-9


def test_a_torque_reserve_keeps_that_share_of_tau_max_free(box, batch, solved):
    """With torque_reserve r a stop's planned bound stays within (1 − r) τ_max: the stops
    are no shorter than without the reserve, longer where the limits bind, and feasible
    under the reserve's own margin."""
    cfg = dataclasses.replace(CFG, torque_reserve=0.1)
    paths, states = batch
    tp = jnp.full(states.gamma.shape, CFG.t_wc)
    res = _solver(cfg)(box, paths, states, tp)
    both = np.asarray(res.feasible) & np.asarray(solved.feasible)
    assert both.sum() >= B // 2
    ts, ts0 = np.asarray(res.ts)[both], np.asarray(solved.ts)[both]
    assert np.all(ts >= ts0 - CFG.tol)
    assert np.any(ts > ts0 + 1e-3)
    margin = jax.vmap(lambda p, s, T: stop_margin(box, p, s, T, cfg))(paths, states, res.ts)
    assert np.all(np.asarray(margin)[both] <= 0.0)
    with pytest.raises(ValueError, match="torque_reserve"):
        StopTimeConfig(torque_reserve=1.0)
