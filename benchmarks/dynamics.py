"""Inverse-dynamics benchmark: rnea and ia_rnea against MuJoCo C and Pinocchio.

Prints Markdown: oracle agreement, enclosure width over the sampled hull, and ns per
evaluation single-call and vmapped over 10^3..10^6 states, with the device, versions,
XLA_FLAGS and git commit. ``--json PATH`` also writes the figures.

    make bench                        # CPU (XLA_FLAGS from rssm_jax.configure_cpu)
    python benchmarks/dynamics.py --max-batch 1000000 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from rssm_jax.dynamics import METHODS, friction, ia_rnea, rnea  # noqa: E402
from rssm_jax.io import from_mjcf, to_mjcf  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box, sample_params  # noqa: E402
from rssm_jax.study import git_commit  # noqa: E402

SKEW = os.path.join(os.path.dirname(__file__), "..", "tests", "test_robot.py")


def _states(robot, key, count):
    k1, k2, k3 = jax.random.split(key, 3)
    q = jax.random.uniform(k1, (count, robot.n), minval=robot.q_lo, maxval=robot.q_hi)
    qd = jax.random.uniform(k2, (count, robot.n), minval=-robot.qd_max, maxval=robot.qd_max)
    qdd = 5.0 * jax.random.normal(k3, (count, robot.n))
    return q, qd, qdd


def _time(f, *args, reps=5):
    """Median wall time (s) of f(*args) after one warm-up call that compiles it."""
    jax.block_until_ready(f(*args))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def _skew_xml():
    sys.path.insert(0, os.path.dirname(SKEW))
    from test_robot import SKEW_MJCF  # the non-z-axis chain of the tests

    return SKEW_MJCF


def oracle_errors(count=1000):
    """Max |rnea − friction − mj_inverse| over ``count`` random states (N m)."""
    import mujoco

    out = {}
    for name, xml in (("panda", to_mjcf(panda())), ("skew5", _skew_xml())):
        robot = from_mjcf(xml)
        q, qd, qdd = (np.asarray(x) for x in _states(robot, jax.random.PRNGKey(0), count))
        ours = np.array(jax.jit(jax.vmap(rnea, in_axes=(None, 0, 0, 0)))(robot, q, qd, qdd))
        ours -= np.asarray(jax.vmap(friction, in_axes=(None, 0))(robot, qd))
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        err = 0.0
        for k in range(count):
            d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(m, d)
            err = max(err, float(np.max(np.abs(ours[k] - d.qfrc_inverse))))
        out[name] = err
    return out


def widths(box, n_states=20, n_robots=4000):
    """Mean enclosure width / sampled hull per method, and escapes (must be 0)."""
    q, qd, qdd = _states(box.nominal, jax.random.PRNGKey(1), n_states)
    robots = jax.vmap(lambda k: sample_params(k, box))(
        jax.random.split(jax.random.PRNGKey(2), n_robots)
    )
    taus = jax.jit(
        jax.vmap(jax.vmap(rnea, in_axes=(None, 0, 0, 0)), in_axes=(0, None, None, None))
    )(robots, q, qd, qdd)
    hull = taus.max(0) - taus.min(0)
    out = {}
    for method in METHODS:
        iv = jax.jit(jax.vmap(lambda a, b, c, m=method: ia_rnea(box, a, b, c, method=m)))(
            q, qd, qdd
        )
        escapes = int(jnp.sum((taus < iv.lo[None]) | (taus > iv.hi[None])))
        out[method] = dict(
            ratio=float(jnp.mean(iv.width / hull)),
            per_joint=[round(float(x), 2) for x in jnp.mean(iv.width / hull, axis=0)],
            escapes=escapes,
        )
    return out


def timings(box, batches):
    robot = box.nominal
    fns = {"rnea": lambda q, qd, qdd: rnea(robot, q, qd, qdd)}
    for method in METHODS:
        fns[f"ia_rnea[{method}]"] = lambda q, qd, qdd, m=method: ia_rnea(box, q, qd, qdd, method=m)
    out = {}
    for name, f in fns.items():
        row = {}
        q, qd, qdd = (x[0] for x in _states(robot, jax.random.PRNGKey(3), 1))
        single = jax.jit(f)
        row["single"] = _time(single, q, qd, qdd, reps=200) * 1e9
        batched = jax.jit(jax.vmap(f))
        for b in batches:
            q, qd, qdd = _states(robot, jax.random.PRNGKey(4), b)
            row[b] = _time(batched, q, qd, qdd, reps=5) / b * 1e9
        out[name] = row
    return out


def c_baselines(count=20000):
    """ns per call of mujoco.mj_inverse and pinocchio.rnea on the Panda, from Python loops."""
    out = {}
    robot = panda()
    q, qd, qdd = (np.asarray(x) for x in _states(robot, jax.random.PRNGKey(5), count))
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string(to_mjcf(robot))
        d = mujoco.MjData(m)
        t = time.perf_counter()
        for k in range(count):
            d.qpos[:], d.qvel[:], d.qacc[:] = q[k], qd[k], qdd[k]
            mujoco.mj_inverse(m, d)
        out["mujoco.mj_inverse (C, Python loop)"] = (time.perf_counter() - t) / count * 1e9
    except ImportError:
        pass
    try:
        import tempfile

        import pinocchio as pin

        with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False) as fh:
            fh.write(to_mjcf(robot))
        model = pin.buildModelFromMJCF(fh.name)
        data = model.createData()
        t = time.perf_counter()
        for k in range(count):
            pin.rnea(model, data, q[k], qd[k], qdd[k])
        out["pinocchio.rnea (C++, Python loop)"] = (time.perf_counter() - t) / count * 1e9
        # The binding's own cost, to read the loop figures against.
        t = time.perf_counter()
        for _ in range(count):
            pin.neutral(model)
        out["pinocchio.neutral (binding overhead floor)"] = (time.perf_counter() - t) / count * 1e9
    except ImportError:
        pass
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-batch", type=int, default=1_000_000)
    ap.add_argument("--json", default=None)
    ap.add_argument("--skip-oracles", action="store_true")
    args = ap.parse_args(argv)
    batches = [b for b in (1_000, 10_000, 100_000, 1_000_000) if b <= args.max_batch]
    box = param_box(panda(), Uncertainty(payload_mass=(0.0, 1.0)))
    dev = jax.devices()[0]
    info = dict(
        device=f"{dev.platform}: {dev.device_kind}",
        jax=jax.__version__,
        python=platform.python_version(),
        cpu=platform.processor() or platform.machine(),
        cores=os.cpu_count(),
        XLA_FLAGS=os.environ.get("XLA_FLAGS", ""),
        git_commit=git_commit(),
    )
    t0 = time.perf_counter()
    res = dict(info=info)
    if not args.skip_oracles:
        try:
            res["oracle_max_err"] = oracle_errors()
        except ImportError:
            res["oracle_max_err"] = "mujoco not installed"
    res["width_over_hull"] = widths(box)
    res["ns_per_eval"] = timings(box, batches)
    res["baselines_ns"] = c_baselines()
    res["wall_s"] = time.perf_counter() - t0

    print("## Inverse dynamics benchmark\n")
    for k, v in info.items():
        print(f"- {k}: `{v}`")
    print(f"- wall time: {res['wall_s']:.1f} s\n")
    if isinstance(res.get("oracle_max_err"), dict):
        print("Max |rnea − friction − mj_inverse| over 1000 random states (N m):\n")
        for k, v in res["oracle_max_err"].items():
            print(f"- {k}: {v:.2e}")
        print()
    print(
        "Enclosure width / sampled hull (Panda, Sect. 4.1 bounds, payload [0, 1] kg, "
        "20 states × 4000 sampled robots):\n"
    )
    print("| method | mean ratio | per joint | escapes |\n|---|---|---|---|")
    for k, v in res["width_over_hull"].items():
        print(f"| {k} | {v['ratio']:.2f} | {v['per_joint']} | {v['escapes']} |")
    print("\nns per evaluation (jitted; single call is one state, latency-bound):\n")
    cols = ["single"] + batches
    print("| function | " + " | ".join(f"batch {c}" if c != "single" else c for c in cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for k, row in res["ns_per_eval"].items():
        print(f"| {k} | " + " | ".join(f"{row[c]:.1f}" for c in cols) + " |")
    r = res["ns_per_eval"]
    big = batches[-1]
    print(
        f"\nia_rnea[regressor] / rnea at batch {big}: "
        f"{r['ia_rnea[regressor]'][big] / r['rnea'][big]:.2f}"
    )
    if res["baselines_ns"]:
        print("\nBaselines on this host's CPU (ns per call):\n")
        for k, v in res["baselines_ns"].items():
            print(f"- {k}: {v:.0f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
