"""Times one study config by stage on the device it runs on.

    python benchmarks/study.py configs/quick.toml [--runs N] [--json F]

Stages: task draw; compile (the first chunk's wall minus a steady chunk's); the
simulation's steady wall; and, at one device's batch (its share of the slots the
runs stream through: all runs × bounds lanes on one GPU, 8 on a CPU device), the
per-check cost of the chunk and of each part of a check
(:func:`rssm_jax.simulate.check_costs`: the stop-time solve, the plant period, five
bare ``mjx.step`` calls, each a program of a chunk's checks) times the checks
simulated, against the measured steady wall; then the summary, tables and Fig. 6 (I/O).
On several devices each streams its runs in a thread of its own and their chunks end at
different times, so the compile / steady split of the wall is only rough there (run
with ``XLA_FLAGS=--xla_force_host_platform_device_count=1`` on a CPU for a clean one).
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
import time

import _study_args

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import study as st  # noqa: E402


def main(argv=None):
    args, cfg = _study_args.parse(__doc__, argv)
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
    L_all, L = L, B
    costs = sim.check_costs(jax.tree.map(lambda x: x[:B], inputs), robot, simcfg)
    parts_s = {k: costs[k] for k in ("check", "solve", "plant", "step", "supervisor")}
    out["per_check_s"] = parts_s
    out["part_compile_s"] = costs["compile"]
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
    names = dict(check="check + plant period (the chunk)", solve="stop-time solve alone",
                 plant="plant period alone", step="bare mjx.step x5",
                 supervisor="rest of the check (check - solve - plant)")
    for k, v in parts_s.items():
        comp = costs["compile"].get(k)
        note = "" if comp is None else f", compile {comp:.1f} s"
        print(f"| — {names[k]} | {v * n_checks:.1f} | {v * 1e3:.3f} ms per check of {L} lanes "
              f"(one device's slots){note} |")
    print(f"| summary, tables, Fig. 6 | {out['io_s']:.1f} | |")
    print(f"| simulate() total | {wall:.1f} | |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(info=info, **out), fh, indent=1)


if __name__ == "__main__":
    main()
