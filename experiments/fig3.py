"""Fig. 3: top-view frames of one closed-loop run around a safety stop.

python experiments/fig3.py [--out results/figures/fig3] [--run 1] [--seed 0]

The run is run ``--run`` of the 20-run benchmark batch (benchmarks/simulate.py: seed
``--seed``, payload in [0, 1] kg, IA-RNEA planning), simulated alone on the CPU; run 1 of
seed 0 stops at t ≈ 0.3, 5.1 and 10.0 s. The frames bracket the first stop after ``--after``
seconds: before it, stopping, stopped, restarting and moving again.
"""

import argparse
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import supervisor  # noqa: E402
from rssm_jax.human import human_capsules  # noqa: E402
from rssm_jax.plots import fig3_frames  # noqa: E402
from rssm_jax.safety import zone_segments  # noqa: E402

BATCH = 20  # the benchmark's batch: run i of it is the same task, robot and phase here


def simulate_one(run: int, seed: int = 0, payload: float = 1.0, horizon: float = 13.0):
    """One run of the benchmark batch (``rssm_jax.simulate.example_inputs``), recorded
    at every check and plant step. Returns (robot, inputs of the run, SimConfig, record
    of the run (numpy, no run axis), metrics of the run)."""
    robot, batch = sim.example_inputs(BATCH, payload, seed)
    inputs = jax.tree.map(lambda x: x[run : run + 1], batch)
    cfg = sim.SimConfig(horizon_s=horizon, record_every=1, record_plant=True)
    metrics, rec = sim.simulate(inputs, robot, cfg)
    rec = {k: v[0] for k, v in rec.items()}
    metrics = {k: np.asarray(v)[0] for k, v in metrics.__dict__.items()}
    one = jax.tree.map(lambda x: x[0], inputs)
    return robot, one, cfg, rec, metrics


def frame_times(t, mode, after: float) -> list[float]:
    """Six frame times around the first stop that begins after ``after`` s."""
    stopping = np.flatnonzero((mode == supervisor.STOPPING) & (t >= after))
    if stopping.size == 0:
        raise SystemExit(f"no stop after t = {after} s in this run; try another --run")
    i0 = stopping[0]
    stopped = i0 + np.flatnonzero(mode[i0:] == supervisor.STOPPED)[0]
    restart = stopped + np.flatnonzero(mode[stopped:] == supervisor.RESTARTING)[0]
    moving = restart + np.flatnonzero(mode[restart:] != supervisor.RESTARTING)[0]
    return [
        t[i0] - 0.6,
        t[i0],
        0.5 * (t[stopped] + t[restart]),
        t[restart] + 0.05,
        t[moving] + 0.3,
        t[moving] + 1.0,
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/figures/fig3")
    ap.add_argument("--run", type=int, default=1, help="run of the 20-run batch")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=float, default=13.0, help="simulated s (>= 10)")
    ap.add_argument("--cols", type=int, default=6, help="panels per row")
    ap.add_argument("--after", type=float, default=1.0, help="frame the first stop after (s)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    robot, one, cfg, rec, m = simulate_one(args.run, args.seed, horizon=args.horizon)
    print(
        f"simulated run {args.run} (seed {args.seed}): R-STOPS {m['r_stops']}, "
        f"T-TIME {m['t_time_s']:.2f} s, wall {time.perf_counter() - t0:.1f} s"
    )
    t, mode = rec["t"], rec["mode"]
    dt = cfg.plant.dt
    frames = []
    for tf in frame_times(t, mode, args.after):
        i = int(np.clip(np.searchsorted(t, tf - 1e-9), 0, t.size - 1))  # the check at tf
        q = rec["plant_q"][int(round(t[i] / dt))]  # the plant state at that check
        a, b = zone_segments(robot, cfg.safety, q)
        hum = human_capsules(cfg.human, t[i], one.phase)
        frames.append((t[i], mode[i], a, b, rec["radii"][i], hum.a, hum.b, hum.radius))
    cols = [np.asarray(c) for c in zip(*frames, strict=True)]
    print(fig3_frames(*cols[:5], cfg.safety.r_v, *cols[5:], args.out, ncols=args.cols))


if __name__ == "__main__":
    main()
