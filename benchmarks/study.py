"""Times one study config by stage on the device it runs on.

    python benchmarks/study.py configs/quick.toml [--runs N] [--json F]

Stages: task draw; compile (the first chunk's wall minus a steady chunk's); the
simulation's steady wall; and, at one device's batch (its share of the slots the
runs stream through: all runs × bounds lanes on one GPU, 8 on a CPU device), the
per-check cost of each part of a check measured alone — the stop-time solve, the zone
radii and danger test, 5 plant steps (computed-torque control + MJX step) — times the
checks simulated, against the measured steady wall; then the summary, tables and Fig. 6
(I/O). The parts are timed in isolation, so their sum need not equal the fused whole.
On several devices each streams its runs in a thread of its own and their chunks end at
different times, so the compile / steady split of the wall is only rough there (run
with ``XLA_FLAGS=--xla_force_host_platform_device_count=1`` on a CPU for a clean one).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from rssm_jax import plant as plant_mod  # noqa: E402
from rssm_jax import safety, stoptime  # noqa: E402
from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import study as st  # noqa: E402
from rssm_jax.config import load_config  # noqa: E402
from rssm_jax.human import human_capsules  # noqa: E402
from rssm_jax.trajectory import joint_state, nominal_timing  # noqa: E402


def _median(f, *a, reps=5):
    jax.block_until_ready(f(*a))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(f(*a))
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    if args.runs is not None:
        cfg = cfg.replace("study", runs=args.runs)
    robot = cfg.robot()
    R, bounds = cfg["study"]["runs"], cfg["study"]["payload_bounds"]
    simcfg = cfg.sim(robot)
    out = {}

    t0 = time.perf_counter()
    inputs = jax.block_until_ready(st.study_inputs(cfg, robot))
    out["tasks_s"] = time.perf_counter() - t0
    L = R * len(bounds)

    chunks = []
    t1 = time.perf_counter()
    metrics, _ = sim.simulate(
        inputs, robot, simcfg, progress=lambda t, d, n: chunks.append((t, time.perf_counter()))
    )
    wall = time.perf_counter() - t1
    walls = np.diff([t1] + [c[1] for c in chunks])
    steady = float(np.median(walls[1:])) if len(walls) > 1 else float("nan")
    out.update(
        lanes=L,
        simulated_s=chunks[-1][0],
        simulate_wall_s=wall,
        first_chunk_s=float(walls[0]),
        steady_chunk_s=steady,
        compile_s=float(walls[0] - steady),
        chunks=len(walls),
    )
    n_checks = round(chunks[-1][0] / simcfg.check_dt)
    per_chunk = simcfg.checks_per_chunk

    # The parts of one check at one device's batch: its share of the slots the runs
    # stream through (all lanes on one GPU; 8 per device on a CPU).
    B = -(-sim.default_slots(L) // len(jax.devices()))
    inputs = jax.tree.map(lambda x: x[:B], inputs)
    L_all, L = L, B
    rng = np.random.default_rng(0)
    t_n = simcfg.supervisor.t_n
    states = jax.vmap(lambda t: nominal_timing(t, t_n))(jnp.asarray(rng.uniform(0, t_n, L)))
    tr = jax.vmap(stoptime.stop_transition)(states)
    scfg = simcfg.stop_time
    solve = jax.jit(jax.vmap(lambda m, p, s: stoptime.transition_time(m, p, s, scfg.t_wc, scfg)))
    q, qd, qdd = jax.vmap(joint_state)(inputs.path, states)
    T = jnp.full((L,), 0.05)
    phases = inputs.phase

    def zones(q, qd, p, s, ph, T):
        h = human_capsules(simcfg.human, 1.0, ph)
        r = safety.zone_radii(robot, simcfg.safety, q, qd, T, (p, s), h)
        return safety.danger(robot, simcfg.safety, q, r, h)

    zone = jax.jit(jax.vmap(zones))
    pl = plant_mod.make_plant(robot, simcfg.plant)
    fields = jax.vmap(lambda tr_: plant_mod.run_fields(pl, tr_))(inputs.true)
    data = jax.vmap(lambda q0: plant_mod.init_data(pl, q0))(q)

    def five(f, tr_, d, qr, qdr, qddr):
        def one(d, _):
            tau, _ = plant_mod.control(robot, simcfg.plant, d.qpos, d.qvel, qr, qdr, qddr)
            return plant_mod.step(pl, f, tr_, simcfg.plant, d, tau), None

        return jax.lax.scan(one, d, None, length=simcfg.supervisor_period)[0]

    plant5 = jax.jit(jax.vmap(five))
    parts_s = {
        "stop-time solve": _median(solve, inputs.model, inputs.path, tr),
        "zones + danger": _median(zone, q, qd, inputs.path, states, phases, T),
        "plant (5 steps)": _median(plant5, fields, inputs.true, data, q, qd, qdd),
    }
    out["per_check_s"] = parts_s
    out["checks"] = n_checks
    steady_total = steady * (len(walls) - 1) + (walls[0] - out["compile_s"])
    out["steady_total_s"] = float(steady_total)

    t2 = time.perf_counter()
    rows = st.batch_rows(metrics, bounds, range(R))
    import pandas as pd

    from rssm_jax.plots import fig6_boxplots

    df = pd.DataFrame(rows)
    summary = st.summarise(df)
    with tempfile.TemporaryDirectory() as d:
        df.to_csv(os.path.join(d, "runs.csv"))
        with open(os.path.join(d, "t.md"), "w") as fh:
            fh.write(st.table1_markdown(summary))
        fig6_boxplots(df, os.path.join(d, "fig6"))
    out["io_s"] = time.perf_counter() - t2

    dev = jax.devices()[0]
    commit = st.git_commit()
    info = dict(device=f"{dev.platform}: {dev.device_kind} x{len(jax.devices())}",
                jax=jax.__version__, python=platform.python_version(),
                XLA_FLAGS=os.environ.get("XLA_FLAGS", ""), git_commit=commit,
                config=args.config, runs=R, bounds=len(bounds), checks_per_chunk=per_chunk)
    print("# Study by stage\n")
    for k, v in info.items():
        print(f"- {k}: `{v}`")
    print("\n| stage | s | note |\n| --- | --- | --- |")
    print(f"| task draw | {out['tasks_s']:.1f} | {R} tasks and their inputs |")
    print(f"| compile (first chunk − steady chunk) | {out['compile_s']:.1f} | |")
    print(f"| simulation, steady | {steady_total:.1f} | {L_all} lanes, {n_checks} checks, "
          f"{out['simulated_s']:.0f} simulated s, {steady_total / max(n_checks, 1) * 1e3:.2f} "
          f"ms per check |")
    for k, v in parts_s.items():
        print(f"| — {k}, alone | {v * n_checks:.1f} | {v * 1e3:.3f} ms per check of {L} lanes "
              "(one device's slots) |")
    print(f"| summary, tables, Fig. 6 | {out['io_s']:.1f} | |")
    print(f"| simulate() total | {wall:.1f} | |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(info=info, **out), fh, indent=1)


if __name__ == "__main__":
    main()
