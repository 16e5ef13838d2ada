"""A 10-variant sweep run as one batched study and as ten separate studies.

    python benchmarks/sweep.py                       # 100 runs: 2 000 lanes (a GPU)
    python benchmarks/sweep.py --runs 4 --costs      # a CPU-sized run, with the check's parts
    python benchmarks/sweep.py --separate 1          # the batch, and one point alone

The sweep: 5 reaction times × 2 human speeds over Table 1's config, payload bounds 0 and
1.5 kg (``--runs`` × 2 × 10 lanes). Each study is a ``python -m rssm_jax run`` of its own
(a fresh process, XLA's persistent cache off), as a user runs them: the batched sweep
with ``--set sweep.KEY=[...]``, each separate variant with ``--set KEY=value``. Prints
each wall time, the ratio, the lane-checks per second (the supervisor checks the runs
needed until done, or to the horizon, over the wall time) and whether every variant's
runs.csv rows match the batched sweep's (integers equal, floats within 1e-9). With
``--costs`` it also splits one check of the whole batch into the supervisor, the
stop-time solve and the plant (:func:`rssm_jax.simulate.check_costs`).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import pandas as pd

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
AXES = {"safety.reaction_time": (0.005, 0.010, 0.015, 0.020, 0.025), "human.speed": (1.3, 1.6)}
# A turn slow enough for the slower human (HumanConfig checks the hands' speed).
BASE = ("human.turn_s=2.1",)


def _run(config, out, runs, bounds, sets) -> float:
    """Wall time (s) of one ``rssm_jax run`` in a fresh process."""
    env = dict(os.environ, RSSM_JAX_CACHE="")
    cmd = [sys.executable, "-m", "rssm_jax", "run", config, "--out", out, "--runs", str(runs),
           "--set", f"study.payload_bounds={json.dumps(list(bounds))}"]
    for s in (*BASE, *sets):
        cmd += ["--set", s]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _compare(batched: pd.DataFrame, alone: pd.DataFrame, point: dict) -> tuple[bool, float]:
    """(integers and flags equal, max relative float difference) of a variant's rows."""
    pick = np.ones(len(batched), bool)
    for k, v in point.items():
        pick &= np.isclose(batched[k].to_numpy(), v, rtol=0, atol=1e-12)
    a = batched[pick].drop(columns=list(point)).reset_index(drop=True)
    b = alone.reset_index(drop=True)
    same, worst = len(a) == len(b), 0.0
    for c in b.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if y.dtype.kind == "f":
            fin = np.isfinite(x) & np.isfinite(y)
            same &= bool(np.array_equal(np.isfinite(x), np.isfinite(y)))
            d = np.abs(x[fin] - y[fin]) / np.maximum(1.0, np.abs(y[fin]))
            worst = max(worst, float(d.max(initial=0.0)))
        else:
            same &= bool(np.array_equal(x, y))
    return same, worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/table1.toml")
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--bounds", default="0.0,1.5", help="payload bounds (kg)")
    ap.add_argument("--costs", action="store_true", help="split a check into its parts")
    ap.add_argument("--separate", type=int, default=10,
                    help="how many of the points to run as separate studies too")
    ap.add_argument("--out", default=None, help="keep the studies' folders here")
    ap.add_argument("--json", default=None, help="write the figures as JSON too")
    args = ap.parse_args(argv)
    bounds = tuple(float(b) for b in args.bounds.split(","))
    points = [dict(zip(AXES, c, strict=True)) for c in itertools.product(*AXES.values())]
    out = args.out or tempfile.mkdtemp(prefix="rssm_sweep_")
    sweep = [f"sweep.{k}={json.dumps(list(v))}" for k, v in AXES.items()]
    t_batched = _run(args.config, os.path.join(out, "batched"), args.runs, bounds, sweep)
    walls, matches, worst = [], [], 0.0
    batched = pd.read_csv(os.path.join(out, "batched", "runs.csv"))
    for i, p in enumerate(points[: args.separate]):
        d = os.path.join(out, f"variant_{i}")
        walls.append(_run(args.config, d, args.runs, bounds, [f"{k}={v}" for k, v in p.items()]))
        same, w = _compare(batched, pd.read_csv(os.path.join(d, "runs.csv")), p)
        matches.append(same)
        worst = max(worst, w)
        if args.json:  # each wall as it comes, should the run be cut short
            with open(args.json, "w") as fh:
                json.dump(dict(batched_wall_s=t_batched, separate_walls_s=walls,
                               rows_match=all(matches), max_rel_float_diff=worst), fh)
    with open(os.path.join(out, "batched", "provenance.json")) as fh:
        prov = json.load(fh)
    plant = prov["config"]["plant"]["dt"]
    check_dt = 5 * plant  # the supervisor's 200 Hz: a check every 5 plant steps
    t_end = np.where(batched["done"], batched["t_time_s"], prov["config"]["study"]["horizon_s"])
    lane_checks = float(np.sum(np.round(t_end / check_dt)))
    info = dict(
        device=prov["device"], jax=prov["jax"], XLA_FLAGS=prov["XLA_FLAGS"],
        git_commit=prov["git_commit"], lanes=len(batched), variants=len(points),
        batched_wall_s=round(t_batched, 1), separate_wall_s=round(sum(walls), 1),
        separate_walls_s=[round(w, 1) for w in walls],
        lane_checks=int(lane_checks),
        batched_lane_checks_per_s=round(lane_checks / t_batched),
        rows_match=all(matches), max_rel_float_diff=worst,
    )
    if len(walls) == len(points):
        info.update(speedup=round(sum(walls) / t_batched, 2),
                    separate_lane_checks_per_s=round(lane_checks / sum(walls)))
    for part in ("walls", "costs"):  # the walls are kept if the split fails or runs out
        if part == "costs" and args.costs:
            info["check_costs_s"] = _costs(args, bounds)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(info, fh, indent=1)
    print("\n## Sweep: one batch against separate studies\n")
    for k, v in info.items():
        print(f"- {k}: `{v}`")


def _costs(args, bounds) -> dict:
    """One check of the batched sweep's lanes, split (seconds per check)."""
    import rssm_jax

    rssm_jax.configure_cpu()
    import jax

    jax.config.update("jax_enable_x64", True)
    from rssm_jax import simulate as sim
    from rssm_jax.config import load_config
    from rssm_jax.study import sweep_batches

    sets = [f"study.runs={args.runs}", f"study.payload_bounds={json.dumps(list(bounds))}",
            *BASE, *(f"sweep.{k}={json.dumps(list(v))}" for k, v in AXES.items())]
    cfg = load_config(os.path.join(ROOT, args.config), sets)
    robot = cfg.robot()
    ((simcfg, inputs),) = sweep_batches(cfg, robot)
    costs = sim.check_costs(inputs, robot, simcfg)
    return {k: ({n: round(x, 3) for n, x in v.items()} if isinstance(v, dict) else round(v, 6))
            for k, v in costs.items()}


if __name__ == "__main__":
    main()
