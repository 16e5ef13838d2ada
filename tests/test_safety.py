"""Safety-zone radii (eq. 2, 11), zones of the Panda and the danger test."""

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rssm_jax.geometry import Capsule
from rssm_jax.human import HumanConfig, human_capsules
from rssm_jax.io import to_mjcf
from rssm_jax.robot import from_mdh, panda
from rssm_jax.safety import (
    PANDA_ZONES,
    SafetyConfig,
    check_zones,
    clearance,
    danger,
    reaction_distance,
    rest_radii,
    stopping_distance,
    zone_capsules,
    zone_radii,
    zone_segments,
    zone_speeds,
    zone_terms,
)
from rssm_jax.trajectory import (
    PANDA_READY,
    TimingState,
    joint_state,
    make_path,
    nominal_timing,
    path_eval,
    stop_distance,
)

ROBOT = panda(tool_length=0.1)
CFG = SafetyConfig()
HUMAN_CFG = HumanConfig()
# A Panda task segment from the ready pose; checks at t0 = 0.9 s, t* = t0 + t_r.
PATH = make_path(
    np.array([PANDA_READY, np.array(PANDA_READY) + [0.8, 0.5, -0.6, 0.6, 0.7, -0.5, 0.9]]), 2.0
)
T0 = 0.9


def _state(t):
    ts = nominal_timing(t, PATH.duration)
    q, qd, _ = joint_state(PATH, ts)
    return ts, q, qd


@functools.cache
def _jit_terms(cfg):
    return jax.jit(lambda q, qd, T, st, human: zone_terms(ROBOT, cfg, q, qd, T, (PATH, st), human))


def _terms(cfg, q, qd, T, st, human):
    """zone_terms on the Panda task, compiled once per config (inputs cast to f64 arrays)."""
    f64 = lambda x: jnp.asarray(x, jnp.float64)
    return _jit_terms(cfg)(f64(q), f64(qd), f64(T), jax.tree.map(f64, st), human)


def test_defaults_and_zone_points_match_mujoco():
    assert (CFG.t_r, CFG.xi, CFG.r_v, CFG.v_h, CFG.quad_points) == (0.005, 0.01, 0.08, 1.6, 16)
    assert CFG.zones == PANDA_ZONES
    np.testing.assert_array_equal(check_zones(ROBOT, CFG), [[2, 4], [4, 5], [5, 7], [7, 9]])
    m = mujoco.MjModel.from_xml_string(to_mjcf(ROBOT))
    d = mujoco.MjData(m)
    q = np.asarray(PANDA_READY) + 0.3
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    xpos = lambda name: d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)]
    tool = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")]
    a, b = zone_segments(ROBOT, CFG, jnp.asarray(q))
    np.testing.assert_allclose(
        a, [xpos("link2"), xpos("link4"), xpos("link5"), xpos("link7")], atol=1e-12
    )
    np.testing.assert_allclose(b, [xpos("link4"), xpos("link5"), xpos("link7"), tool], atol=1e-12)
    np.testing.assert_allclose(xpos("link2"), [0.0, 0.0, 0.333], atol=1e-12)  # shoulder
    caps = zone_capsules(ROBOT, CFG, jnp.asarray(q))
    np.testing.assert_array_equal(caps.radius, [0.08] * 4)


def test_bad_zones_and_values_raise():
    with pytest.raises(ValueError, match="link9"):
        check_zones(ROBOT, SafetyConfig(zones=(("link2", "link9"),)))
    with pytest.raises(ValueError, match="link9"):
        zone_segments(ROBOT, SafetyConfig(zones=(("link2", "link9"),)), jnp.zeros(7))
    with pytest.raises(ValueError, match="'elbow'"):
        SafetyConfig(zones=(("link2", "elbow"),))
    with pytest.raises(ValueError, match="link0"):
        SafetyConfig(zones=(("link0", "tool"),))
    with pytest.raises(ValueError, match="r_v"):
        SafetyConfig(r_v=(0.08, 0.08))
    with pytest.raises(ValueError, match="r_v"):
        SafetyConfig(r_v=-0.01)
    with pytest.raises(ValueError, match="t_r"):
        SafetyConfig(t_r=-0.005)
    with pytest.raises(ValueError, match="quadrature"):
        SafetyConfig(quadrature="simpson")
    with pytest.raises(ValueError, match="quad_points"):
        SafetyConfig(quad_points=1)
    with pytest.raises(ValueError, match="xi"):
        SafetyConfig(xi=jnp.asarray(float("nan")))


def test_config_leaves_trace_through_jit_and_vmap():
    f = jax.jit(lambda cfg, T: rest_radii(cfg, T))
    np.testing.assert_allclose(f(CFG, 0.1), np.full(4, 0.08 + 1.6 * 0.105 + 0.01), atol=1e-15)
    t_r = jnp.array([0.005, 0.01, 0.02])
    out = jax.vmap(lambda t: rest_radii(SafetyConfig(t_r=t, r_v=(0.1, 0.1, 0.1, 0.1)), 0.0))(t_r)
    np.testing.assert_allclose(out[:, 0], 0.1 + 1.6 * t_r + 0.01, atol=1e-15)


def test_robot_at_rest():
    q = jnp.asarray(PANDA_READY)
    rest = TimingState(jnp.asarray(0.4), jnp.asarray(0.0), jnp.asarray(0.0))
    human = human_capsules(HUMAN_CFG, 1.0)
    for T in (0.0, 0.03, 0.2):
        terms = _terms(CFG, q, jnp.zeros(7), T, rest, human)
        np.testing.assert_array_equal(terms.s_r, 0.0)
        np.testing.assert_array_equal(terms.s_s, 0.0)
        expect = 0.08 + 1.6 * (0.005 + T) + 0.01
        np.testing.assert_allclose(terms.radius, np.full(4, expect), atol=1e-15)
        np.testing.assert_allclose(rest_radii(CFG, T), np.full(4, expect), atol=1e-15)
    per_zone = SafetyConfig(r_v=(0.08, 0.07, 0.06, 0.05))
    np.testing.assert_allclose(
        rest_radii(per_zone, 0.1), np.array([0.08, 0.07, 0.06, 0.05]) + 1.6 * 0.105 + 0.01
    )
    np.testing.assert_array_equal(zone_capsules(ROBOT, per_zone, q).radius, per_zone.r_v)


def test_radii_grow_with_stop_time():
    st, q, qd = _state(T0 + CFG.t_r)
    _, q0, qd0 = _state(T0)
    human = human_capsules(HUMAN_CFG, 1.0)
    Ts = np.array([0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5])
    out = [_terms(CFG, q0, qd0, T, st, human) for T in Ts]
    radius = np.array([o.radius for o in out])
    s_s = np.array([o.s_s for o in out])
    assert np.all(np.diff(radius, axis=0) > 0)
    assert np.all(np.diff(s_s, axis=0) > 0)  # the stop covers more of the path
    assert np.all(s_s[0] == 0) and np.all(out[0].s_r > 0)
    np.testing.assert_allclose([o.s_h for o in out], 1.6 * (0.005 + Ts), atol=1e-15)


# A one-joint arm: joint frame 0 at the base origin rotating about z, the tool point at
# radius L, so zone link1 → tool spans [0, L] along the arm, in the plane z = 0.
L, R_V = 0.5, 0.08
ARM = from_mdh(
    [[0.0, 0.0, 0.0, 0.0]],
    mass=[1.0],
    com=[[0.0, 0.0, 0.0]],
    inertia=[[0.01, 0.0, 0.0, 0.01, 0.0, 0.01]],
    fv=[0.0],
    fc=[0.0],
    tau_max=[10.0],
    qd_max=[2.0],
    q_lo=[-3.0],
    q_hi=[3.0],
    tool_pos=(L, 0.0, 0.0),
    name="arm1",
)
ARM_CFG = SafetyConfig(zones=(("link1", "tool"),), r_v=R_V)
ARM_PATH = make_path(np.array([[0.0], [1.5]]), 2.0)
H_POINT = 1.5 * np.array([np.cos(0.9), np.sin(0.9), 0.0])
H_CAPS = Capsule(jnp.asarray(H_POINT[None]), jnp.asarray(H_POINT[None]), jnp.array([0.0]))


def _tip(theta):
    return L * np.array([np.cos(theta), np.sin(theta), 0.0])


def test_stopping_distance_by_hand_on_one_joint():
    """The tip b moves toward the human point h the whole stop, the closest point of the
    zone to h stays b, and b_e = b (L + r_v)/L while |ȧ_e| = (r_v/L)|ḃ|, so
    v_s = (L + r_v)/L · ḃ·δ = −(L + r_v)/L · d|b − h|/dt and
    S_s = (L + r_v)/L (|b(θ*) − h| − |b(θ_end) − h|)."""
    st = nominal_timing(0.6, ARM_PATH.duration)  # γ* = 0.3, γ̇* = 0.5 1/s
    T = 0.4
    theta0 = float(path_eval(ARM_PATH, st.gamma)[0][0])
    theta1 = float(path_eval(ARM_PATH, st.gamma + stop_distance(st, T))[0][0])
    assert 0.2 < theta0 < theta1 < 0.9 - 0.1  # h stays ahead of the tip

    def by_hand(h):
        d = lambda theta: np.linalg.norm(_tip(theta) - h)
        return (L + R_V) / L * (d(theta0) - d(theta1))

    f = jax.jit(lambda T, caps: stopping_distance(ARM, ARM_CFG, T, (ARM_PATH, st), caps))
    # δ points at the nearest capsule by surface distance: h with a far point, then h
    # with a point whose segment is farther than h but whose surface is nearer (radius
    # 0.6 at 2 m).
    far = np.array([-2.0, -2.0, 0.0])
    big = H_POINT * 2.0 / 1.5
    got = []
    for pts, radii, target in (
        ([far, H_POINT], [0.0, 0.0], H_POINT),
        ([H_POINT, big], [0.0, 0.6], big),
    ):
        caps = Capsule(jnp.asarray(pts), jnp.asarray(pts), jnp.asarray(radii))
        got.append(float(f(T, caps)[0]))
        np.testing.assert_allclose(got[-1], by_hand(target), rtol=1e-10)
        assert float(f(0.0, caps)[0]) == 0.0  # T = 0: no stop, no NaN
    assert got[0] > 0.05 and abs(got[1] - got[0]) > 1e-3 * got[0]


def test_full_speed_option_and_quadrature_rules():
    """project=False: v = max(|ȧ_e|, |ḃ_e|) = (L + r_v) θ̇, so S_s = (L + r_v)(θ_end − θ*),
    above the projected value; the trapezoid rule converges to the Gauss value."""
    st = nominal_timing(0.6, ARM_PATH.duration)
    T = 0.4
    theta0 = float(path_eval(ARM_PATH, st.gamma)[0][0])
    theta1 = float(path_eval(ARM_PATH, st.gamma + stop_distance(st, T))[0][0])
    cfgs = (
        ARM_CFG,
        SafetyConfig(zones=ARM_CFG.zones, r_v=R_V, project=False),
        SafetyConfig(zones=ARM_CFG.zones, r_v=R_V, quadrature="trapezoid", quad_points=201),
    )
    f = jax.jit(lambda T: [stopping_distance(ARM, c, T, (ARM_PATH, st), H_CAPS)[0] for c in cfgs])
    proj, full, trap = (float(x) for x in f(T))
    np.testing.assert_allclose(full, (L + R_V) * (theta1 - theta0), rtol=1e-10)
    assert full > 1.05 * proj
    np.testing.assert_allclose(trap, proj, rtol=1e-4)


def test_reaction_distance_by_hand_on_one_joint():
    """S_r = t_r (v(t0) + v(t*)) / 2 with v = (L + r_v)/L · |ḃ·δ|, ḃ = L θ̇ (−sin θ, cos θ, 0),
    δ = (h − b)/|h − b|."""
    t_r = ARM_CFG.t_r

    def v_hand(t):
        ts = nominal_timing(t, ARM_PATH.duration)
        theta, thetad, _ = (float(x[0]) for x in joint_state(ARM_PATH, ts))
        b = _tip(theta)
        bd = L * thetad * np.array([-np.sin(theta), np.cos(theta), 0.0])
        delta = (H_POINT - b) / np.linalg.norm(H_POINT - b)
        return (L + R_V) / L * abs(bd @ delta), theta, thetad

    v0, th0, thd0 = v_hand(0.6 - t_r)
    v1, _, _ = v_hand(0.6)
    q0, qd0 = jnp.array([th0]), jnp.array([thd0])
    st = nominal_timing(0.6, ARM_PATH.duration)

    @jax.jit
    def terms(q0, qd0):
        return (
            zone_speeds(ARM, ARM_CFG, q0, qd0, H_CAPS),
            reaction_distance(ARM, ARM_CFG, q0, qd0, H_CAPS, (ARM_PATH, st)),
            reaction_distance(ARM, ARM_CFG, q0, qd0, H_CAPS),
        )

    v, s_r, s_r_rect = terms(q0, qd0)
    np.testing.assert_allclose(v, [v0], rtol=1e-12)
    np.testing.assert_allclose(s_r, [0.5 * t_r * (v0 + v1)], rtol=1e-12)
    np.testing.assert_allclose(s_r_rect, [t_r * v0], rtol=1e-12)


def test_danger_flips_at_the_zone_boundary():
    cfg = SafetyConfig(zones=(("link4", "link5"),))
    q = jnp.asarray(PANDA_READY)
    a, b = (np.asarray(x[0]) for x in zone_segments(ROBOT, cfg, q))
    axis = (b - a) / np.linalg.norm(b - a)
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)
    mid = 0.5 * (a + b)
    r_sz, r_h = 0.19, 0.06

    def human_at(d):
        p = mid + d * normal
        return Capsule(jnp.asarray([p]), jnp.asarray([p + 0.05 * normal]), jnp.array([r_h]))

    f = lambda d: bool(danger(ROBOT, cfg, q, jnp.array([r_sz]), human_at(d)))
    edge = r_sz + r_h
    assert f(edge - 1e-9) and not f(edge + 1e-9)
    assert f(0.0) and not f(1.0)
    np.testing.assert_allclose(
        clearance(ROBOT, cfg, q, r_sz, human_at(0.4))[0, 0], 0.4 - edge, atol=1e-12
    )


def test_jit_vmap_over_runs_and_gradient():
    """A batch of runs (states, stop times, human phases) at once; finite gradients."""
    ts = jnp.array([0.5, 0.9, 1.4]) + CFG.t_r
    Ts = jnp.array([0.03, 0.06, 0.1])
    phases = jnp.array([0.0, 3.0, 6.5])

    def inputs(t, phase):
        st = nominal_timing(t, PATH.duration)
        q0, qd0, _ = joint_state(PATH, nominal_timing(t - CFG.t_r, PATH.duration))
        return st, q0, qd0, human_capsules(HUMAN_CFG, t, phase)

    def one(t, T, phase):
        st, q0, qd0, human = inputs(t, phase)
        r = zone_radii(ROBOT, CFG, q0, qd0, T, (PATH, st), human)
        return r, danger(ROBOT, CFG, q0, r, human)

    r, dang = jax.jit(jax.vmap(one))(ts, Ts, phases)
    assert r.shape == (3, 4) and dang.shape == (3,)
    for i in range(3):
        st, q0, qd0, human = inputs(ts[i], phases[i])
        ri = _terms(CFG, q0, qd0, Ts[i], st, human).radius
        np.testing.assert_allclose(r[i], ri, rtol=1e-12)
        assert bool(dang[i]) == bool(danger(ROBOT, CFG, q0, ri, human))
    # Gradients through the whole radius (one-joint arm: cheap to compile) are finite,
    # with respect to T, the state and the human, also where the zone touches the human.
    st = nominal_timing(0.6, ARM_PATH.duration)
    q0, qd0, _ = joint_state(ARM_PATH, nominal_timing(0.595, ARM_PATH.duration))

    def total(T, q0, qd0, h):
        human = Capsule(h[None], h[None], jnp.array([0.0]))
        return jnp.sum(zone_radii(ARM, ARM_CFG, q0, qd0, T, (ARM_PATH, st), human))

    grad = jax.jit(jax.grad(total, argnums=(0, 1, 2, 3)))
    for h in (jnp.asarray(H_POINT), jnp.array([0.2, 0.0, 0.0]), jnp.zeros(3)):
        g = grad(0.05, q0, qd0, h)
        assert all(np.all(np.isfinite(x)) for x in g), g
        assert g[0] > 1.6  # S_h alone grows at v_h


def test_zone_terms_match_the_separate_terms():
    """zone_terms batches the speeds; the separate terms, and the stop given as a callable,
    give the same values."""
    from rssm_jax.trajectory import stop_timing

    st = nominal_timing(0.6, ARM_PATH.duration)
    q0, qd0, _ = joint_state(ARM_PATH, nominal_timing(0.595, ARM_PATH.duration))
    T = 0.3
    stop_fn = lambda tau: joint_state(ARM_PATH, stop_timing(st, T, tau))[:2]

    @jax.jit
    def all_terms(q0, qd0):
        return (
            zone_terms(ARM, ARM_CFG, q0, qd0, T, (ARM_PATH, st), H_CAPS),
            reaction_distance(ARM, ARM_CFG, q0, qd0, H_CAPS, (ARM_PATH, st)),
            stopping_distance(ARM, ARM_CFG, T, (ARM_PATH, st), H_CAPS),
            zone_terms(ARM, ARM_CFG, q0, qd0, T, stop_fn, H_CAPS),
        )

    terms, s_r, s_s, terms_fn = all_terms(q0, qd0)
    np.testing.assert_allclose(terms.s_r, s_r, rtol=1e-13)
    np.testing.assert_allclose(terms.s_s, s_s, rtol=1e-13)
    np.testing.assert_allclose(terms.radius, terms_fn.radius, rtol=1e-13)
    np.testing.assert_allclose(
        terms.radius, R_V + terms.s_r + terms.s_s + 1.6 * (0.005 + T) + 0.01, rtol=1e-14
    )
    assert terms.s_r[0] > 0 and terms.s_s[0] > 0
