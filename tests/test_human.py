"""The simulated human: trapezoidal walk, π turns, cycle, capsules, validation."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rssm_jax.geometry import segment_distance
from rssm_jax.human import (
    CAPSULE_NAMES,
    HumanConfig,
    body_segments,
    human_capsules,
    human_pose,
    speed_bound,
)

CFG = HumanConfig()
DT = 1e-3
TIMES = np.arange(0.0, CFG.cycle_s + DT / 2, DT)


@jax.jit
def _trace(ts, phase):
    pose = jax.vmap(lambda t: human_pose(CFG, t, phase))(ts)
    caps = jax.vmap(lambda t: human_capsules(CFG, t, phase))(ts)
    return pose, caps


@pytest.fixture(scope="module")
def trace():
    pose, caps = _trace(jnp.asarray(TIMES), 0.0)
    return jax.tree.map(np.asarray, pose), jax.tree.map(np.asarray, caps)


def test_defaults_as_documented():
    c = CFG
    assert (c.speed, c.accel, c.path_length, c.cycle_s) == (1.6, 2.0, 2.0, 10.0)
    assert (c.origin, c.direction) == ((0.5, 0.0), (0.0, 1.0))
    assert (c.head_radius, c.chest_radius, c.arm_radius) == (0.12, 0.17, 0.06)
    assert c.walk_s == pytest.approx(2.0 / 1.6 + 1.6 / 2.0)
    assert speed_bound(c) == 1.6
    hash(c)  # static config: jit can key on it


def test_trapezoid_reaches_but_never_exceeds_speed(trace):
    pose, _ = trace
    sp = np.linalg.norm(pose.velocity, axis=-1)
    assert sp.max() <= CFG.speed + 1e-12
    np.testing.assert_allclose(sp.max(), CFG.speed, rtol=1e-12)
    # Accelerates at accel from rest: speed a t over the first speed / accel seconds.
    ta = CFG.speed / CFG.accel
    early = TIMES < ta
    np.testing.assert_allclose(sp[early], CFG.accel * TIMES[early], atol=1e-12)
    # Cruise lasts (L − v²/a) / v at exactly the speed.
    cruise = np.abs(sp - CFG.speed) < 1e-12
    n_half = (CFG.path_length - CFG.speed**2 / CFG.accel) / CFG.speed / DT
    assert abs(cruise.sum() - 2 * n_half) <= 4
    # Position is the integral of the velocity (trapezoid rule on the 1 ms grid).
    y = pose.position[:, 1]
    vy = pose.velocity[:, 1]
    np.testing.assert_allclose(np.diff(y), 0.5 * DT * (vy[1:] + vy[:-1]), atol=CFG.accel * DT**2)


def test_covers_path_each_half_cycle_on_the_documented_line(trace):
    pose, _ = trace
    half = CFG.cycle_s / 2
    p = lambda t: np.asarray(human_pose(CFG, t).position)
    L, (x0, c) = CFG.path_length, CFG.origin
    np.testing.assert_allclose(p(0.0), [x0, c - L / 2, CFG.floor_z], atol=1e-15)
    np.testing.assert_allclose(p(half) - p(0.0), [0, L, 0], atol=1e-12)
    np.testing.assert_allclose(p(CFG.cycle_s) - p(half), [0, -L, 0], atol=1e-12)
    np.testing.assert_allclose(p(CFG.walk_s), p(half - 1e-9), atol=1e-12)  # at rest after walking
    y = pose.position[:, 1]
    np.testing.assert_allclose([y.min(), y.max()], [c - L / 2, c + L / 2], atol=1e-12)
    np.testing.assert_allclose(pose.position[:, 0], x0, atol=0)


def test_turns_by_pi_at_each_end(trace):
    pose, _ = trace
    h = lambda t: float(human_pose(CFG, t).heading)
    w, tr, half = CFG.walk_s, CFG.turn_s, CFG.cycle_s / 2
    # Facing the walking direction: +y (π/2), then −y (3π/2), then +y again.
    assert h(0.5 * w) == pytest.approx(np.pi / 2, abs=1e-15)
    assert h(w + tr) - h(w) == pytest.approx(np.pi, abs=1e-12)
    assert h(half + 0.5 * w) == pytest.approx(3 * np.pi / 2, abs=1e-12)
    assert h(half + w + tr) - h(half + w) == pytest.approx(np.pi, abs=1e-12)
    walking = np.linalg.norm(pose.velocity, axis=-1) > 0
    turning = pose.heading_rate > 0
    assert not np.any(walking & turning)  # walk and turn never overlap
    assert turning.any()
    # The facing direction is the walking direction whenever the human walks.
    fwd = np.stack([np.cos(pose.heading), np.sin(pose.heading)], -1)
    v = pose.velocity[walking, :2]
    np.testing.assert_allclose(np.sum(fwd[walking] * v, -1), np.linalg.norm(v, axis=-1), atol=1e-12)


def test_cycle_repeats_and_phase_shifts_time():
    ts = jnp.asarray([0.0, 1.3, 2.2, 4.9, 6.1, 9.7])
    a = _trace(ts, 0.0)[1]
    b = _trace(ts + CFG.cycle_s, 0.0)[1]
    c = _trace(ts - 3 * CFG.cycle_s, 0.0)[1]
    d = _trace(ts - 2.5, 2.5)[1]
    for other in (b, c, d):
        np.testing.assert_allclose(other.a, a.a, atol=1e-12)
        np.testing.assert_allclose(other.b, a.b, atol=1e-12)


def test_capsules_shapes_radii_and_posture(trace):
    _, caps = trace
    assert caps.a.shape == (TIMES.size, 6, 3) and caps.radius.shape == (TIMES.size, 6)
    np.testing.assert_array_equal(caps.radius[0], [0.12, 0.17, 0.06, 0.06, 0.06, 0.06])
    cfg = HumanConfig(head_radius=0.1, chest_radius=0.2, arm_radius=0.05)
    np.testing.assert_array_equal(human_capsules(cfg, 0.3).radius, [0.1, 0.2] + [0.05] * 4)
    P = body_segments(CFG)
    assert len(CAPSULE_NAMES) == P.shape[0] == 6
    ua, fa = CAPSULE_NAMES.index("upper_arm_left"), CAPSULE_NAMES.index("forearm_left")
    np.testing.assert_allclose(np.linalg.norm(P[:, 1] - P[:, 0], axis=-1)[[ua, fa]], [0.3, 0.3])
    np.testing.assert_allclose(P[ua, 1], P[fa, 0])  # the forearm hangs from the elbow
    np.testing.assert_allclose(P[ua + 1], P[ua] * [1, -1, 1])  # right arm mirrors the left
    # Rigid body: segment lengths never change along the motion.
    lengths = np.linalg.norm(caps.b - caps.a, axis=-1)
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0], lengths.shape), atol=1e-12)


def test_every_capsule_point_stays_below_the_speed_bound(trace):
    _, caps = trace
    v = np.concatenate([np.diff(caps.a, axis=0), np.diff(caps.b, axis=0)], axis=1) / DT
    sp = np.linalg.norm(v, axis=-1)
    assert sp.max() <= speed_bound(CFG) * (1 + 1e-6)
    assert sp.max() >= 0.99 * CFG.speed
    fast = HumanConfig(turn_s=1.8, cycle_s=10.0)  # still allowed: hands at ~1.48 m/s
    assert fast.turn_s == 1.8


def test_the_human_enters_the_robot_workspace(trace):
    _, caps = trace
    base_axis = (jnp.array([0.0, 0.0, CFG.floor_z]), jnp.array([0.0, 0.0, 0.333]))
    d = np.asarray(segment_distance(caps.a, caps.b, *base_axis)) - caps.radius
    near = d.min(axis=0)
    assert near[CAPSULE_NAMES.index("chest")] == pytest.approx(0.5 - 0.17, abs=1e-9)
    assert near.min() < 0.2  # a hand comes within 0.2 m of the base axis
    assert near.min() > CFG.base_radius  # but never into the base
    # The arms pass at the heights of the Panda's links (base frame 0…1 m).
    arm_z = caps.b[:, 2:, 2]
    assert 0.0 < arm_z.min() and arm_z.max() < 1.0


def test_jit_vmap_over_phases():
    phases = jnp.linspace(0.0, CFG.cycle_s, 5, endpoint=False)
    caps = jax.jit(jax.vmap(lambda p: human_capsules(CFG, 1.0, p)))(phases)
    assert caps.a.shape == (5, 6, 3)
    for i, p in enumerate(np.asarray(phases)):
        np.testing.assert_allclose(caps.a[i], human_capsules(CFG, 1.0 + p).a, atol=1e-12)
    # The config also travels as a (leafless) jit argument.
    caps2 = jax.jit(human_capsules)(CFG, 1.0)
    np.testing.assert_allclose(caps2.a, human_capsules(CFG, 1.0).a, atol=0)


def test_parked_human_stands_still():
    cfg = HumanConfig(speed=0.0, origin=(0.6, 0.2))
    a = human_capsules(cfg, 0.0)
    b = human_capsules(cfg, 7.3)
    np.testing.assert_array_equal(a.a, b.a)
    pose = human_pose(cfg, 3.0)
    np.testing.assert_allclose(pose.position, [0.6, 0.2, cfg.floor_z])
    assert float(jnp.linalg.norm(pose.velocity)) == 0.0 and speed_bound(cfg) == 0.0


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(origin=(0.1, 0.0)), "origin"),
        (dict(origin=(-0.05, 0.0)), "origin"),
        (dict(origin=(0.7, 0.7), direction=(1.0, 1.0)), "origin"),
        (dict(origin=(0.3, 0.0)), "capsule enters the robot base"),
        (dict(direction=(0.0, 0.0)), "direction"),
        (dict(forearm_dir=(0.0, 1.0, 0.0), turn_s=2.5), "forearm_left capsule enters"),
        (dict(speed=-1.6), "speed"),
        (dict(head_radius=-0.1), "head_radius"),
        (dict(arm_radius=-0.01), "arm_radius"),
        (dict(accel=0.5), "accel"),
        (dict(accel=0.0), "accel"),
        (dict(cycle_s=6.0), "cycle_s"),
        (dict(turn_s=0.5), "turn_s"),
        (dict(path_length=float("nan")), "path_length"),
        (dict(upper_arm_dir=(0.0, 0.0, 0.0)), "upper_arm_dir"),
        (dict(chest_z=(1.3, 1.0)), "chest_z"),
    ],
)
def test_bad_configs_raise_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        HumanConfig(**kw)


def test_valid_variants_construct():
    cfg = dataclasses.replace(CFG, origin=(-0.8, 0.0), path_length=3.0, cycle_s=12.0)
    caps = human_capsules(cfg, 0.0)
    np.testing.assert_allclose(caps.a[1, :2], [-0.8, -1.5])


def test_path_along_any_direction():
    """A line at 45° through (0.6, -0.6): the walk covers origin ± direction L/2, facing
    along it, and the default line is the same as the one given explicitly."""
    cfg = HumanConfig(origin=(0.6, -0.6), direction=(1.0, 1.0))
    d = np.array([1.0, 1.0]) / np.sqrt(2.0)
    np.testing.assert_allclose(cfg.direction, d, atol=1e-15)
    p0 = np.asarray(human_pose(cfg, 0.0).position)
    p1 = np.asarray(human_pose(cfg, cfg.walk_s).position)
    np.testing.assert_allclose(p0[:2], np.array([0.6, -0.6]) - d, atol=1e-12)
    np.testing.assert_allclose(p1[:2], np.array([0.6, -0.6]) + d, atol=1e-12)
    assert float(human_pose(cfg, 0.0).heading) == pytest.approx(np.pi / 4)
    explicit = HumanConfig(origin=(0.5, 0.0), direction=(0.0, 2.0))
    assert explicit == CFG
    np.testing.assert_array_equal(human_capsules(explicit, 3.3).a, human_capsules(CFG, 3.3).a)
