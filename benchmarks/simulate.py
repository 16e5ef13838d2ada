"""Closed-loop MJX simulation with the paper's defaults: a metrics table and wall time.

    python benchmarks/simulate.py --runs 20                 # the 20-run check
    python benchmarks/simulate.py --runs 20 --json m.json   # also the per-run metrics

Runs: random tasks (seeded), true robots drawn in the Sect. 4.1 box with payload in
[0, --payload] kg, human phases spread over the cycle; IA-RNEA planning (regressor form).
Prints the device, versions, XLA_FLAGS, git commit, compile and run wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax.stoptime import StopTimeConfig  # noqa: E402
from rssm_jax.study import git_commit  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--payload", type=float, default=1.0, help="payload bound (kg)")
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grid", type=int, default=32)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    robot, inputs = sim.example_inputs(args.runs, args.payload, args.seed)
    jax.block_until_ready(inputs)
    t_tasks = time.perf_counter() - t0
    cfg = sim.SimConfig(
        horizon_s=args.horizon, stop_time=StopTimeConfig(grid=args.grid, samples=args.samples)
    )
    chunks = []

    def progress(t_sim, n_done, n):
        chunks.append((t_sim, n_done, time.perf_counter() - t1))
        print(f"  t_sim {t_sim:5.1f} s  done {n_done}/{n}  wall {chunks[-1][2]:6.1f} s", flush=True)

    t1 = time.perf_counter()
    metrics, _ = sim.simulate(inputs, robot, cfg, progress=progress)
    wall = time.perf_counter() - t1
    dev = jax.devices()[0]
    info = dict(
        device=f"{dev.platform}: {dev.device_kind} x{len(jax.devices())}",
        jax=jax.__version__,
        python=platform.python_version(),
        XLA_FLAGS=os.environ.get("XLA_FLAGS", ""),
        git_commit=git_commit(),
        runs=args.runs,
        payload_kg=args.payload,
        stop_time=f"grid {args.grid}, samples {args.samples}",
        task_draw_s=round(t_tasks, 1),
        first_chunk_s=round(chunks[0][2], 1) if chunks else None,
        simulate_wall_s=round(wall, 1),
        simulated_s=chunks[-1][0] if chunks else 0.0,
    )
    print("\n## Closed-loop simulation\n")
    for k, v in info.items():
        print(f"- {k}: `{v}`")
    m = {k: np.asarray(v) for k, v in metrics.__dict__.items()}
    print(
        "\n| run | t_s [ms] | r_sz,1..4 [m] | T-TIME [s] | R-STOPS | infeasible | "
        "max τ/τmax | sat. | max err [mrad] | min clearance [m] | done |"
    )
    print("|---" * 11 + "|")
    for i in range(args.runs):
        print(
            f"| {i} | {m['ts_ms'][i]:.1f} | {' '.join(f'{x:.3f}' for x in m['r_sz'][i])} | "
            f"{m['t_time_s'][i]:.2f} | {m['r_stops'][i]} | {m['n_infeasible'][i]} | "
            f"{m['max_ratio'][i].max():.2f} | {m['saturations'][i]} | "
            f"{1e3 * m['max_error'][i]:.2f} | {m['min_clearance'][i]:.3f} | {m['done'][i]} |"
        )
    print(
        f"\nmean: t_s {m['ts_ms'].mean():.1f} ms, r_sz {np.round(m['r_sz'].mean(0), 3)} m, "
        f"T-TIME {m['t_time_s'][m['done']].mean():.2f} s (done {m['done'].sum()}/{args.runs}), "
        f"R-STOPS {m['r_stops'].mean():.1f}; min clearance while moving "
        f"{m['min_clearance'].min():.3f} m (must be > 0); stops {m['r_stops'].sum()}, "
        f"saturated steps {m['saturations'].sum()}, infeasible checks {m['n_infeasible'].sum()}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(info=info, metrics={k: v.tolist() for k, v in m.items()}), fh, indent=1)


if __name__ == "__main__":
    main()
