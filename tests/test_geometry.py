"""Capsules, Ericson segment distance (vs brute force) and forward kinematics (vs MuJoCo)."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from rssm_jax.geometry import (
    Capsule,
    capsule_distance,
    flange_frame,
    joint_frames,
    kinematic_points,
    pairwise_closest_points,
    pairwise_distance,
    point_names,
    point_velocity,
    segment_closest_points,
    tool_point,
)
from rssm_jax.io import to_mjcf
from rssm_jax.robot import panda

N_SAMPLES = 801  # points per segment for the brute-force reference

# (p1, q1, p2, q2, exact distance): every degenerate case of Ericson's algorithm.
CASES = {
    "collinear_overlap": ([0, 0, 0], [1, 0, 0], [0.5, 0, 0], [2, 0, 0], 0.0),
    "collinear_disjoint": ([0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], 1.0),
    "parallel_overlap": ([0, 0, 0], [1, 0, 0], [0.3, 0.5, 0], [0.8, 0.5, 0], 0.5),
    "parallel_disjoint": ([0, 0, 0], [1, 0, 0], [2, 1, 0], [3, 1, 0], np.sqrt(2.0)),
    "antiparallel_disjoint": ([0, 0, 0], [1, 0, 0], [3, 1, 0], [2, 1, 0], np.sqrt(2.0)),
    "parallel_contained": ([0, 0, 0], [2, 0, 0], [0.5, 0, 0.3], [1.5, 0, 0.3], 0.3),
    "identical": ([0, 0, 1], [1, 1, 1], [0, 0, 1], [1, 1, 1], 0.0),
    "point_vs_segment": ([0.5, 1, 0], [0.5, 1, 0], [0, 0, 0], [1, 0, 0], 1.0),
    "segment_vs_point": ([0, 0, 0], [1, 0, 0], [1.5, 0, 2], [1.5, 0, 2], np.sqrt(4.25)),
    "point_vs_point": ([1, 2, 3], [1, 2, 3], [4, 6, 3], [4, 6, 3], 5.0),
    "coincident_points": ([1, 2, 3], [1, 2, 3], [1, 2, 3], [1, 2, 3], 0.0),
    "crossing": ([-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], 0.0),
    "crossing_oblique": ([-1, -1, 0], [1, 1, 0], [1, -1, 0], [-0.5, 0.5, 0], 0.0),
    "skew": ([-1, 0, 0], [1, 0, 0], [0, -1, 1], [0, 1, 1], 1.0),
    "skew_clamped_both": ([0, 0, 0], [1, 0, 0], [2, 1, 1], [2, 3, 1], np.sqrt(3.0)),
    "t_touching": ([0, 0, 0], [2, 0, 0], [1, 0, 0], [1, 1, 0], 0.0),
    "endpoints_touching": ([0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 1], 0.0),
    "near_parallel": ([0, 0, 0], [1, 0, 0], [0, 1e-3, 0], [1, 1e-3, 1e-10], 1e-3),
}


def _brute(p1, q1, p2, q2, n=N_SAMPLES):
    u = np.linspace(0.0, 1.0, n)[:, None]
    a = p1 + u * (q1 - p1)
    b = p2 + u * (q2 - p2)
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1))
    return d.min()


def _check_against_brute(p1, q1, p2, q2, out):
    s, t, c1, c2, dist = (np.asarray(x) for x in out)
    assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
    np.testing.assert_allclose(c1, p1 + s * (q1 - p1), atol=1e-14)
    np.testing.assert_allclose(c2, p2 + t * (q2 - p2), atol=1e-14)
    np.testing.assert_allclose(dist, np.linalg.norm(c1 - c2), atol=1e-14)
    ref = _brute(p1, q1, p2, q2)
    # Sampling step h on each segment: the sampled minimum is within (h1 + h2) / 2 above.
    h = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / (N_SAMPLES - 1)
    assert dist <= ref + 1e-12, (dist, ref)
    assert ref - dist <= 0.5 * h + 1e-12, (dist, ref, h)


@pytest.mark.parametrize("name", list(CASES))
def test_degenerate_cases_exact_and_brute_force(name):
    p1, q1, p2, q2, exact = (np.asarray(x, dtype=float) for x in CASES[name])
    out = jax.jit(segment_closest_points)(p1, q1, p2, q2)
    np.testing.assert_allclose(float(out[-1]), exact, atol=1e-12)
    _check_against_brute(p1, q1, p2, q2, out)
    # Symmetric in the order of the segments and of each segment's endpoints.
    for args in ((p2, q2, p1, q1), (q1, p1, q2, p2)):
        np.testing.assert_allclose(float(segment_closest_points(*args)[-1]), exact, atol=1e-12)


def test_crossing_points_coincide():
    p1, q1, p2, q2, _ = (np.asarray(x, dtype=float) for x in CASES["crossing_oblique"])
    s, t, c1, c2, dist = segment_closest_points(p1, q1, p2, q2)
    np.testing.assert_allclose(c1, c2, atol=1e-15)
    np.testing.assert_allclose(c1, [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose([s, t], [0.5, 2.0 / 3.0], atol=1e-15)


def test_random_segments_vs_brute_force():
    rng = np.random.default_rng(0)
    n = 60
    P = rng.normal(size=(n, 4, 3))
    # A third of the pairs near-parallel, some with tiny or zero length segments.
    P[: n // 3, 3] = (
        P[: n // 3, 2]
        + (P[: n // 3, 1] - P[: n // 3, 0]) * rng.uniform(-2, 2, size=(n // 3, 1))
        + 1e-7 * rng.normal(size=(n // 3, 3))
    )
    P[n // 3 : n // 3 + 5, 1] = P[n // 3 : n // 3 + 5, 0] + 1e-13
    P[n // 3 + 5 : n // 3 + 10, 3] = P[n // 3 + 5 : n // 3 + 10, 2]
    out = jax.jit(jax.vmap(segment_closest_points))(P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    for i in range(n):
        _check_against_brute(*P[i], [x[i] for x in out])


def test_gradients_finite_in_degenerate_cases():
    names = list(CASES)
    X = jnp.asarray(np.array([np.asarray(CASES[k][:4], dtype=float) for k in names]))

    def total(x):
        s, t, c1, c2, dist = segment_closest_points(x[0], x[1], x[2], x[3])
        return dist + s + t + jnp.sum(c1) + jnp.sum(c2)

    g = jax.jit(jax.vmap(jax.grad(total)))(X)
    bad = [names[i] for i in range(len(names)) if not np.all(np.isfinite(g[i]))]
    assert not bad, bad
    # Away from contact the distance gradient is the unit vector between closest points.
    gd = jax.grad(lambda x: segment_closest_points(x[0], x[1], x[2], x[3])[-1])(
        X[names.index("skew")]
    )
    np.testing.assert_allclose(gd[2] + gd[3], [0.0, 0.0, 1.0], atol=1e-12)


def test_capsule_and_pairwise_distances():
    c1 = Capsule(
        jnp.array([[0.0, 0, 0], [0, 0, 5]]),
        jnp.array([[1.0, 0, 0], [0, 1, 5]]),
        jnp.array([0.1, 0.2]),
    )
    c2 = Capsule(
        jnp.array([[0.0, 2, 0], [3.0, 0, 0], [0.5, 0, 0.05]]),
        jnp.array([[1.0, 2, 0], [4.0, 0, 0], [0.5, 0, 0.05]]),
        jnp.array([0.3, 0.0, 0.01]),
    )
    D = np.asarray(pairwise_distance(c1, c2))
    assert D.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            one = capsule_distance(
                Capsule(c1.a[i], c1.b[i], c1.radius[i]), Capsule(c2.a[j], c2.b[j], c2.radius[j])
            )
            np.testing.assert_allclose(D[i, j], one, atol=1e-15)
    np.testing.assert_allclose(D[0], [2 - 0.4, 2 - 0.1, 0.05 - 0.11], atol=1e-14)
    s, t, c1p, c2p, dist = pairwise_closest_points(c1.a, c1.b, c2.a, c2.b)
    assert s.shape == (2, 3) and c1p.shape == (2, 3, 3)


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def panda_mj():
    robot = panda(tool_length=0.1)
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot))
    rng = np.random.default_rng(1)
    lo, hi = np.asarray(robot.q_lo), np.asarray(robot.q_hi)
    qs = lo + rng.uniform(size=(6, robot.n)) * (hi - lo)
    return robot, m, qs


def test_fk_matches_mujoco(panda_mj):
    robot, m, qs = panda_mj
    d = mujoco.MjData(m)
    body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}") for i in range(7)]
    site_f = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "flange")
    site_t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")

    @jax.jit
    @jax.vmap
    def fk(q):
        R, o = joint_frames(robot, q)
        Rf, of = flange_frame(robot, q)
        return R, o, Rf, of, tool_point(robot, q), kinematic_points(robot, q)

    R, o, Rf, of, tp, pts = (np.asarray(x) for x in fk(jnp.asarray(qs)))
    for k, q in enumerate(qs):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(o[k], d.xpos[body], atol=1e-12)
        np.testing.assert_allclose(R[k], d.xmat[body].reshape(-1, 3, 3), atol=1e-12)
        np.testing.assert_allclose(of[k], d.site_xpos[site_f], atol=1e-12)
        np.testing.assert_allclose(Rf[k], d.site_xmat[site_f].reshape(3, 3), atol=1e-12)
        np.testing.assert_allclose(tp[k], d.site_xpos[site_t], atol=1e-12)
        names = point_names(robot.n)
        assert pts[k].shape == (len(names), 3)
        np.testing.assert_allclose(pts[k][names.index("base")], 0.0, atol=0)
        np.testing.assert_allclose(pts[k][names.index("link4")], d.xpos[body[3]], atol=1e-12)
        np.testing.assert_allclose(pts[k][names.index("tool")], d.site_xpos[site_t], atol=1e-12)


def test_point_velocity_vs_finite_difference_and_jacobian(panda_mj):
    robot, m, qs = panda_mj
    d = mujoco.MjData(m)
    site_t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tool")
    rng = np.random.default_rng(2)
    fn = lambda q: tool_point(robot, q)
    vel = jax.jit(lambda q, qd: point_velocity(fn, q, qd))
    h = 1e-6
    for q in qs[:3]:
        qd = rng.normal(size=robot.n)
        p, v = vel(jnp.asarray(q), jnp.asarray(qd))
        np.testing.assert_allclose(p, fn(q), atol=1e-15)
        fd = (np.asarray(fn(q + h * qd)) - np.asarray(fn(q - h * qd))) / (2 * h)
        np.testing.assert_allclose(v, fd, atol=1e-8)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jacp = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, None, site_t)
        np.testing.assert_allclose(v, jacp @ qd, atol=1e-12)


def test_fk_rejects_wrong_shape():
    with pytest.raises(ValueError, match="expected shape"):
        joint_frames(panda(), jnp.zeros(6))
