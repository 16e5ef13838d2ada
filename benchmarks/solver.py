"""The stop-time solve's paths side by side: the reference grid (every grid
point in full, ``screen=0``) against the screened grid search (``screen`` >= 1), on the
same batch of states, with their parity; and ia_rnea's throughput against its floor.

The batch mimics a study's lanes: random Panda tasks (Sect. 4.1 box, payload in [0, 1]
kg), three in four lanes a stop from a state on the nominal law or mid-restart, one in
four a restart ramp from rest, each lane planning on its own box, the lanes cycling
through Table 1's payload bounds (one box per lane, as in a study: XLA compiles a box
shared by every lane into another program).

    python benchmarks/solver.py --lanes 35            # the 2-core CPU
    python benchmarks/solver.py --lanes 700 --unroll off   # a GPU (table1's batch is 700)
    python benchmarks/solver.py --lanes 8 --split on       # the accelerators' regressor form

Prints Markdown; --json writes the figures.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from rssm_jax import dynamics, stoptime  # noqa: E402
from rssm_jax.config import load_config  # noqa: E402
from rssm_jax.dynamics import ia_rnea  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box  # noqa: E402
from rssm_jax.study import git_commit  # noqa: E402
from rssm_jax.trajectory import joint_state  # noqa: E402

_spec = importlib.util.spec_from_file_location(
    "_bench_stoptime", os.path.join(os.path.dirname(__file__), "stoptime.py")
)
_bst = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_bst)

# Counted from the jaxpr by benchmarks/flops.py (Panda, point state, regressor method).
IA_RNEA_FLOPS = 21957


def lanes_batch(robot, box, L, n_tasks, seed, cfg):
    paths, states, _ = _bst.make_states(robot, box, L, n_tasks, seed)
    stop = jax.vmap(stoptime.stop_transition)(states)
    t_n = float(paths.segment_time[0]) * (paths.waypoints.shape[1] - 1)
    ramp = jax.vmap(lambda g: stoptime.restart_transition(g, t_n, 0.5, cfg))(states.gamma)
    is_ramp = jnp.arange(L) % 4 == 1
    tr = jax.tree.map(lambda a, b: jnp.where(is_ramp, a, b), ramp, stop)
    rng = np.random.default_rng(seed)
    ts_prev = jnp.where(is_ramp, cfg.t_min, jnp.asarray(rng.uniform(0.02, 0.1, L)))
    return paths, tr, ts_prev


TABLE1 = os.path.join(os.path.dirname(__file__), "..", "configs", "table1.toml")


def lane_boxes(robot, L):
    """(L,) ParamBoxes: lane l plans on the box of Table 1's payload bound l % 7, as
    ``configs/table1.toml`` defines it."""
    cfg = load_config(TABLE1)
    bounds = cfg["study"]["payload_bounds"]
    boxes = [param_box(robot, cfg.uncertainty(b)) for b in bounds]
    pick = np.arange(L) % len(bounds)
    return jax.tree.map(lambda *x: jnp.stack(x)[pick], *boxes)


def timed(f, *a, reps=5):
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*a))
    first = time.perf_counter() - t0
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        jax.block_until_ready(f(*a))
        ts.append(time.perf_counter() - t)
    return out, first, float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", default="35")
    ap.add_argument("--screens", default="0,1,2", help="screen values; 0 is the reference")
    ap.add_argument("--tasks", type=int, default=50)
    ap.add_argument("--ia-sizes", default="", help="batch sizes of the ia_rnea throughput")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--unroll", choices=("auto", "on", "off"), default="auto",
                    help="the link recursions unrolled (auto: on accelerators only)")
    ap.add_argument("--split", choices=("auto", "on", "off"), default="auto",
                    help="the regressor per component (auto: on accelerators only)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    dynamics.UNROLL = {"auto": None, "on": True, "off": False}[args.unroll]
    dynamics.SPLIT = {"auto": None, "on": True, "off": False}[args.split]
    robot = panda()
    box = param_box(robot, Uncertainty(payload_mass=(0.0, 1.0)))
    dev = jax.devices()[0]
    info = dict(device=f"{dev.platform}: {dev.device_kind}", jax=jax.__version__,
                python=platform.python_version(), XLA_FLAGS=os.environ.get("XLA_FLAGS", ""),
                git_commit=git_commit(), unroll=dynamics.unrolled(),
                split=dynamics.split_vectors())
    print("# Stop-time solve: reference grid vs screened search\n")
    for k, v in info.items():
        print(f"- {k}: `{v}`")
    out = dict(info=info, solve=[], ia_rnea=[])
    print("\n| lanes | screen | first call s | steady ms | ms per lane | max abs dts s | "
          "max abs dm | feasible equal | Newton evals mean |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for L in (int(x) for x in args.lanes.split(",")):
        ref = None
        for P in (int(x) for x in args.screens.split(",")):
            cfg = stoptime.StopTimeConfig(screen=P)
            paths, tr, tp = lanes_batch(robot, box, L, args.tasks, args.seed, cfg)
            f = jax.jit(jax.vmap(lambda b, p, s, t, cfg=cfg: stoptime.transition_time(
                b, p, s, t, cfg)))
            res, first, steady = timed(f, lane_boxes(robot, L), paths, tr, tp)
            res = jax.tree.map(np.asarray, res)
            if ref is None:
                ref = res
            fin = np.isfinite(ref.margin) & np.isfinite(res.margin)
            row = dict(lanes=L, screen=P, first_s=first, steady_s=steady,
                       max_dts=float(np.max(np.abs(res.ts - ref.ts))),
                       max_dm=float(np.max(np.abs(res.margin - ref.margin)[fin], initial=0.0)),
                       feasible_equal=bool(np.all(res.feasible == ref.feasible)),
                       newton_mean=float(np.mean(res.iters)))
            out["solve"].append(row)
            print(f"| {L} | {P} | {first:.1f} | {steady * 1e3:.2f} | {steady / L * 1e3:.3f} | "
                  f"{row['max_dts']:.2g} | {row['max_dm']:.2g} | {row['feasible_equal']} | "
                  f"{row['newton_mean']:.2f} |")
    if args.ia_sizes:
        print(f"\n| ia_rnea batch | ns/eval | evals/s | achieved ({IA_RNEA_FLOPS} flops/eval) | "
              "bytes/eval (XLA cost analysis) |")
        print("| --- | --- | --- | --- | --- |")
        paths, states, _ = _bst.make_states(robot, box, 64, args.tasks, args.seed)
        q, qd, qdd = jax.vmap(joint_state)(paths, states)
        rng = np.random.default_rng(args.seed)
        f = jax.jit(jax.vmap(lambda a, b, c: ia_rnea(box, a, b, c)))
        for n in (int(x) for x in args.ia_sizes.split(",")):
            idx = np.arange(n) % 64
            Q = q[idx] + 1e-3 * jnp.asarray(rng.standard_normal((n, 7)))
            _, _, t = timed(f, Q, qd[idx], qdd[idx])
            rate = n / t
            cost = f.lower(Q, qd[idx], qdd[idx]).compile().cost_analysis()
            cost = cost[0] if isinstance(cost, list) else cost
            nbytes = float(cost.get("bytes accessed", float("nan"))) / n
            out["ia_rnea"].append(dict(batch=n, s=t, evals_per_s=rate, bytes_per_eval=nbytes,
                                       tflops=rate * IA_RNEA_FLOPS / 1e12))
            print(f"| {n} | {t / n * 1e9:.2f} | {rate:.3g} | "
                  f"{rate * IA_RNEA_FLOPS / 1e12:.3f} TFLOP/s | {nbytes:.0f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
