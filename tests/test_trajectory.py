"""Paths, timing laws (eq. 3-4), interval enclosures and random tasks."""

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)

from rssm_jax.dynamics import ia_rnea  # noqa: E402
from rssm_jax.interval import Interval  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box  # noqa: E402
from rssm_jax.trajectory import (  # noqa: E402
    PANDA_READY,
    Path,
    TaskConfig,
    TimingState,
    _segment_states,
    joint_state,
    make_path,
    nominal_timing,
    path_eval,
    random_task,
    restart_timing,
    sample_task,
    stop_coefficients,
    stop_distance,
    stop_timing,
    stop_timing_enclosure,
)

RNG = np.random.default_rng(1234)


@pytest.fixture(scope="module")
def robot():
    return panda()


@pytest.fixture(scope="module")
def box(robot):
    return param_box(robot, Uncertainty(payload_mass=(0.0, 1.0)))


@pytest.fixture(scope="module")
def path(robot, box):
    return random_task(jax.random.PRNGKey(7), robot, box)


def _random_stop_states(n, rng=RNG):
    """(γ*, v0, a0, T) with v0 >= 0, a0 of either sign, T over the solver's range."""
    g0 = rng.uniform(0.0, 1.0, n)
    v0 = rng.uniform(0.0, 0.2, n)
    a0 = rng.uniform(-2.0, 2.0, n)
    T = np.exp(rng.uniform(np.log(0.005), np.log(0.5), n))
    return g0, v0, a0, T


# --------------------------------------------------------------------------------------
# Stop law (eq. 3)
# --------------------------------------------------------------------------------------


def test_stop_law_boundary_conditions():
    g0, v0, a0, T = _random_stop_states(200)
    s0 = TimingState(jnp.asarray(g0), jnp.asarray(v0), jnp.asarray(a0))
    start = jax.vmap(stop_timing)(s0, T, jnp.zeros_like(T))
    end = jax.vmap(stop_timing)(s0, T, T)
    np.testing.assert_allclose(start.gamma, g0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(start.gamma_dot, v0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(start.gamma_ddot, a0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(end.gamma_dot, 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(end.gamma_ddot, 0.0, rtol=0, atol=1e-12)
    # The free end position is the closed-form stop distance.
    dg = jax.vmap(stop_distance)(s0, T)
    np.testing.assert_allclose(end.gamma, g0 + dg, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dg, T * (a0 * T + 8 * v0) / 20, rtol=1e-13, atol=0)
    # The polynomial's coefficients: γ̇(T) = γ̈(T) = jerk(T) = 0 exactly in exact arithmetic,
    # here relative to the size of the terms that cancel.
    c3, c4, c5 = stop_coefficients(v0, a0, T)
    terms_v = [v0, a0 * T, 3 * c3 * T**2, 4 * c4 * T**3, 5 * c5 * T**4]
    terms_a = [a0, 6 * c3 * T, 12 * c4 * T**2, 20 * c5 * T**3]
    terms_j = [6 * c3, 24 * c4 * T, 60 * c5 * T**2]
    for terms in (terms_v, terms_a, terms_j):
        scale = sum(np.abs(t) for t in terms)
        assert np.all(np.abs(sum(terms)) <= 1e-12 * scale)
    # Held beyond T.
    late = jax.vmap(stop_timing)(s0, T, 2 * T)
    np.testing.assert_array_equal(late.gamma, end.gamma)
    np.testing.assert_array_equal(late.gamma_dot, 0.0)


def test_stop_law_derivatives_are_consistent():
    """γ from the c3..c5 polynomial, γ̇ and γ̈ from factored forms: d/dτ ties them."""
    g0, v0, a0, T = _random_stop_states(100)
    s = RNG.uniform(0.02, 0.98, 100)
    s0 = TimingState(jnp.asarray(g0), jnp.asarray(v0), jnp.asarray(a0))

    def d_dtau(f):
        return jax.vmap(lambda st, t, tau: jax.jvp(lambda x: f(st, t, x), (tau,), (1.0,))[1])

    dg = d_dtau(lambda st, t, x: stop_timing(st, t, x).gamma)(s0, T, s * T)
    dgd = d_dtau(lambda st, t, x: stop_timing(st, t, x).gamma_dot)(s0, T, s * T)
    ts = jax.vmap(stop_timing)(s0, T, s * T)
    np.testing.assert_allclose(dg, ts.gamma_dot, rtol=1e-9, atol=1e-12)
    scale = np.abs(a0) + v0 / T
    assert np.all(np.abs(dgd - ts.gamma_ddot) <= 1e-9 * scale)


def test_no_reversal_iff_condition():
    g0, v0, a0, T = _random_stop_states(400)
    s0 = TimingState(jnp.asarray(g0), jnp.asarray(v0), jnp.asarray(a0))
    taus = jnp.linspace(0.0, 1.0, 2001)
    gd = jax.vmap(lambda st, t: jax.vmap(lambda u: stop_timing(st, t, u * t).gamma_dot)(taus))(
        s0, T
    )
    ok = 4 * v0 + a0 * T >= 0
    assert ok.any() and (~ok).any()
    assert np.all(np.asarray(gd)[ok] >= 0.0)
    # The condition is tight: when it fails, γ̇ does go negative before the end.
    assert np.all(np.min(np.asarray(gd)[~ok], axis=1) < 0.0)


def test_stop_continuity_with_nominal_and_restart(path):
    t_n = path.duration
    for t_star in RNG.uniform(0.1, float(t_n) - 0.1, 10):
        nom = nominal_timing(t_star, t_n)
        stop0 = stop_timing(nom, 0.05, 0.0)
        for a, b in zip(joint_state(path, nom), joint_state(path, stop0), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        # One-sided time derivative of q just after t* equals the nominal q̇.
        h = 1e-7
        q1 = joint_state(path, stop_timing(nom, 0.05, h))[0]
        q0 = joint_state(path, stop0)[0]
        np.testing.assert_allclose((q1 - q0) / h, joint_state(path, nom)[1], rtol=0, atol=1e-5)
    # A restart state has γ̈ != 0: the stop must match it up to acceleration too.
    rs = restart_timing(0.3, 0.2, t_n, 0.5)
    assert abs(float(rs.gamma_ddot)) > 1e-3
    st = stop_timing(rs, 0.1, 0.0)
    for a, b in zip(joint_state(path, rs), joint_state(path, st), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------------------
# Eq. 4 and the path
# --------------------------------------------------------------------------------------


def test_path_waypoints_and_rest(path):
    W = path.n_segments
    for k in range(W + 1):
        q, dq, ddq = path_eval(path, k / W)
        np.testing.assert_allclose(q, path.waypoints[k], atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, atol=1e-9)
        np.testing.assert_allclose(ddq, 0.0, atol=1e-9)
    # Held outside [0, 1].
    np.testing.assert_array_equal(path_eval(path, -0.3)[0], path.waypoints[0])
    np.testing.assert_array_equal(path_eval(path, 1.7)[0], path.waypoints[-1])
    np.testing.assert_array_equal(path_eval(path, 1.7)[1], 0.0)


def test_path_derivatives_match_autodiff(path):
    gs = jnp.asarray(RNG.uniform(0.0, 1.0, 50))
    q_of = lambda g: path_eval(path, g)[0]
    d1 = jax.vmap(jax.jacfwd(q_of))(gs)
    d2 = jax.vmap(jax.jacfwd(jax.jacfwd(q_of)))(gs)
    _, dq, ddq = jax.vmap(lambda g: path_eval(path, g))(gs)
    np.testing.assert_allclose(d1, dq, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(d2, ddq, rtol=1e-10, atol=1e-8)


def test_eq4_finite_differences(path):
    """q̇ and q̈ of joint_state against central differences of q_s(τ) = q(γ_s(τ))."""
    g0, v0, a0, T = _random_stop_states(40)
    g0 = 0.9 * g0  # keep the stop inside [0, 1]
    v0 = 0.1 + 0 * v0  # the nominal speed 1 / t_n
    s = RNG.uniform(0.05, 0.95, 40)
    for i in range(40):
        st = TimingState(jnp.asarray(g0[i]), jnp.asarray(v0[i]), jnp.asarray(a0[i]))
        tau = s[i] * T[i]
        h = 1e-4 * T[i]
        qs = [joint_state(path, stop_timing(st, T[i], tau + k * h)) for k in (-1, 0, 1)]
        q_fd = (qs[2][0] - qs[0][0]) / (2 * h)
        qd_fd = (qs[2][1] - qs[0][1]) / (2 * h)
        qdd_fd = (qs[2][0] - 2 * qs[1][0] + qs[0][0]) / h**2
        scale_v = 1e-6 * (1 + np.abs(qs[1][1]).max())
        scale_a = 1e-4 * (1 + np.abs(qs[1][2]).max())
        np.testing.assert_allclose(q_fd, qs[1][1], rtol=0, atol=scale_v)
        np.testing.assert_allclose(qd_fd, qs[1][2], rtol=0, atol=scale_a)
        np.testing.assert_allclose(qdd_fd, qs[1][2], rtol=0, atol=100 * scale_a)


def test_nominal_timing():
    st = nominal_timing(jnp.asarray([-1.0, 0.0, 5.0, 10.0, 12.0]), 10.0)
    np.testing.assert_allclose(st.gamma, [0.0, 0.0, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(st.gamma_dot, [0.0, 0.1, 0.1, 0.1, 0.0])
    np.testing.assert_allclose(st.gamma_ddot, 0.0)


def test_restart_law():
    t_n, tr = 10.0, 0.5
    f = lambda t: restart_timing(0.2, t, t_n, tr)
    s0, s1 = f(0.0), f(tr)
    np.testing.assert_allclose([s0.gamma, s0.gamma_dot, s0.gamma_ddot], [0.2, 0, 0], atol=1e-15)
    np.testing.assert_allclose([s1.gamma_dot, s1.gamma_ddot], [1 / t_n, 0.0], atol=1e-14)
    np.testing.assert_allclose(s1.gamma, 0.2 + 0.5 * tr / t_n, atol=1e-14)
    later = f(tr + 1.0)
    np.testing.assert_allclose(later.gamma, s1.gamma + 1.0 / t_n, atol=1e-14)
    np.testing.assert_allclose(later.gamma_dot, 1 / t_n, atol=1e-15)
    for t in RNG.uniform(0.01, 0.49, 20):
        dg = jax.jvp(lambda x: f(x).gamma, (t,), (1.0,))[1]
        dgd = jax.jvp(lambda x: f(x).gamma_dot, (t,), (1.0,))[1]
        np.testing.assert_allclose(dg, f(t).gamma_dot, rtol=1e-10)
        np.testing.assert_allclose(dgd, f(t).gamma_ddot, rtol=1e-10)
        assert f(t).gamma_dot >= 0
    # The motion ends at γ = 1.
    end = restart_timing(0.99, 5.0, t_n, tr)
    assert float(end.gamma) == 1.0 and float(end.gamma_dot) == 0.0


# --------------------------------------------------------------------------------------
# Interval enclosures
# --------------------------------------------------------------------------------------


def _contains(I, x):
    return np.all((np.asarray(I.lo) <= np.asarray(x)) & (np.asarray(x) <= np.asarray(I.hi)))


def test_path_interval_enclosure_sound(path):
    W = path.n_segments
    f = jax.jit(lambda lo, hi: path_eval(path, Interval(lo, hi)))
    pts = jax.jit(jax.vmap(lambda g: path_eval(path, g)))
    for trial in range(120):
        if trial % 3 == 0:  # around a waypoint (segment boundary)
            c = RNG.integers(0, W + 1) / W
            lo, hi = c - RNG.uniform(0, 0.05), c + RNG.uniform(0, 0.05)
        elif trial % 3 == 1:  # tiny
            lo = RNG.uniform(-0.05, 1.05)
            hi = lo + RNG.uniform(0, 1e-4)
        else:  # anything, beyond the ends included
            lo, hi = np.sort(RNG.uniform(-0.1, 1.1, 2))
        enc = f(lo, hi)
        gs = jnp.concatenate([jnp.asarray([lo, hi]), jnp.linspace(lo, hi, 301)])
        vals = pts(gs)
        for E, V in zip(enc, vals, strict=True):
            assert _contains(E, V), (trial, lo, hi)


def test_path_interval_enclosure_tight_within_segment(path):
    # q is monotone per joint inside a segment, so its hull is given by the end values.
    f = jax.jit(lambda lo, hi: path_eval(path, Interval(lo, hi)))
    for _ in range(30):
        k = RNG.integers(0, path.n_segments)
        lo, hi = np.sort(RNG.uniform(k, k + 1, 2)) / path.n_segments
        Q = f(lo, hi)[0]
        a, b = path_eval(path, lo)[0], path_eval(path, hi)[0]
        np.testing.assert_allclose(Q.lo, np.minimum(a, b), atol=1e-10)
        np.testing.assert_allclose(Q.hi, np.maximum(a, b), atol=1e-10)


def test_stop_law_enclosure_sound(path):
    g0, v0, a0, T = _random_stop_states(60)
    enc = jax.jit(
        lambda st, t, lo, hi: (stop_timing_enclosure(st, t, lo, hi),
                               joint_state(path, stop_timing_enclosure(st, t, lo, hi)))
    )
    pts = jax.jit(jax.vmap(
        lambda st, t, tau: (stop_timing(st, t, tau), joint_state(path, stop_timing(st, t, tau))),
        in_axes=(None, None, 0),
    ))
    for i in range(60):
        st = TimingState(jnp.asarray(g0[i]), jnp.asarray(v0[i]), jnp.asarray(a0[i]))
        lo, hi = np.sort(RNG.uniform(0, 1, 2))
        if i % 4 == 0:
            lo, hi = 0.0, 1.0 / 16
        if i % 4 == 1:
            lo, hi = 15.0 / 16, 1.0
        E_t, E_q = enc(st, T[i], lo, hi)
        taus = jnp.linspace(lo, hi, 401) * T[i]
        P_t, P_q = pts(st, T[i], taus)
        assert _contains(E_t.gamma, P_t.gamma), i
        assert _contains(E_t.gamma_dot, P_t.gamma_dot), i
        assert _contains(E_t.gamma_ddot, P_t.gamma_ddot), i
        for E, V in zip(E_q, P_q, strict=True):
            assert _contains(E, V), i


# --------------------------------------------------------------------------------------
# Random tasks
# --------------------------------------------------------------------------------------


def test_random_task_limits(robot, box, path):
    cfg = TaskConfig()
    w = np.asarray(path.waypoints)
    assert w.shape == (6, 7)
    np.testing.assert_allclose(w[0], PANDA_READY)
    assert np.all(w[1:] >= np.asarray(robot.q_lo) + cfg.limit_margin)
    assert np.all(w[1:] <= np.asarray(robot.q_hi) - cfg.limit_margin)
    np.testing.assert_allclose(path.duration, 10.0)
    # Velocity limits hold everywhere (dense nominal sample, not the check points).
    gs = jnp.linspace(0.0, 1.0, 5001)
    tim = jax.vmap(lambda t: nominal_timing(t, path.duration))(gs * path.duration)
    _, qd, qdd = jax.vmap(lambda s: joint_state(path, s))(tim)
    assert np.all(np.abs(qd) <= np.asarray(robot.qd_max) * (1 + 1e-12))
    # Torque limits under the box, on the check points the rejection used (a sampled test).
    u = np.linspace(0.0, 1.0, cfg.check_points)
    gk = ((np.arange(5)[:, None] + u[None]) / 5).ravel()
    tim = jax.vmap(lambda t: nominal_timing(t, path.duration))(jnp.asarray(gk) * path.duration)
    q, qd, qdd = jax.vmap(lambda s: joint_state(path, s))(tim)
    tau = jax.vmap(lambda a, b, c: ia_rnea(box, a, b, c))(q, qd, qdd)
    mag = np.maximum(np.abs(tau.lo), np.abs(tau.hi))
    assert np.all(mag <= np.asarray(robot.tau_max) * (1 + 1e-9))


def test_random_task_deterministic_and_varied(robot, box, path):
    again = random_task(jax.random.PRNGKey(7), robot, box)
    np.testing.assert_array_equal(again.waypoints, path.waypoints)
    other = random_task(jax.random.PRNGKey(8), robot, box)
    assert not np.allclose(other.waypoints[1:], path.waypoints[1:])


def test_sample_task_vmaps_and_flags(robot, box):
    keys = jax.random.split(jax.random.PRNGKey(3), 4)
    draw = jax.jit(jax.vmap(lambda k: sample_task(k, robot, box)))(keys)
    assert draw.path.waypoints.shape == (4, 6, 7)
    assert np.all(np.asarray(draw.valid))
    # An impossible request is flagged (under jit) and raises eagerly.
    tight = TaskConfig(velocity_scale=0.01, candidates=64, torque_candidates=2)
    bad = jax.jit(lambda k: sample_task(k, robot, box, tight))(keys[0])
    assert not bool(bad.valid)
    with pytest.raises(ValueError, match="none of 64 candidates"):
        random_task(keys[0], robot, box, tight)


def test_bad_task_inputs(robot, box):
    with pytest.raises(ValueError, match="ready"):
        random_task(jax.random.PRNGKey(0), robot, box, TaskConfig(ready=(0.0, 0.0)))
    with pytest.raises(ValueError, match="empty range"):
        random_task(jax.random.PRNGKey(0), robot, box, TaskConfig(limit_margin=2.0))
    with pytest.raises(ValueError, match="segment_time"):
        TaskConfig(segment_time=0.0)
    with pytest.raises(ValueError, match="finite"):
        make_path(np.full((6, 7), np.nan))
    with pytest.raises(ValueError, match="W >= 1"):
        make_path(np.zeros((1, 7)))
    p = make_path(np.zeros((6, 7)), 2.0)
    assert isinstance(p, Path) and float(p.duration) == 10.0


def test_sample_task_under_stacked_boxes_passes_each(robot, box):
    """Boxes stacked on a leading axis (a sweep's uncertainties): a candidate passes only
    under all of them, so the task is the one of the widest box when it is among them."""
    wide = param_box(robot, Uncertainty(mass=0.4, inertia=0.4, payload_mass=(0.0, 3.0)))
    both = jax.tree.map(lambda a, b: jnp.stack([a, b]), box, wide)
    keys = jax.random.split(jax.random.PRNGKey(5), 6)
    draw = lambda b: jax.jit(jax.vmap(lambda k: sample_task(k, robot, b)))(keys)
    stacked, alone, under_wide = draw(both), draw(box), draw(wide)
    np.testing.assert_array_equal(stacked.path.waypoints, under_wide.path.waypoints)
    np.testing.assert_array_equal(stacked.valid, under_wide.valid)
    assert np.all(np.asarray(stacked.n_valid) <= np.asarray(alone.n_valid))


def test_sample_task_under_two_methods_passes_each(robot, box):
    """A tuple of methods (a sweep over the IA method): a candidate passes only under each."""
    keys = jax.random.split(jax.random.PRNGKey(5), 3)
    cfg = lambda m: TaskConfig(method=m, torque_candidates=6, check_points=9)
    draw = lambda m: jax.jit(jax.vmap(lambda k: sample_task(k, robot, box, cfg(m))))(keys)
    both, reg, naive = draw(("regressor", "naive")), draw("regressor"), draw("naive")
    n_min = np.minimum(np.asarray(reg.n_valid), np.asarray(naive.n_valid))
    assert np.all(np.asarray(both.n_valid) <= n_min)
    c = cfg("naive")
    assert np.asarray(both.valid).any()
    for w in np.asarray(both.path.waypoints)[np.asarray(both.valid)]:
        states = [x.reshape(-1, 7) for x in _segment_states(jnp.asarray(w), c.segment_time,
                                                             c.check_points)]
        for m in ("regressor", "naive"):
            tau = jax.vmap(lambda a, b, c, m=m: ia_rnea(box, a, b, c, method=m))(*states)
            assert np.all(np.maximum(np.abs(tau.lo), np.abs(tau.hi)) <= np.asarray(robot.tau_max))

