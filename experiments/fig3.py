"""Fig. 3: top-view frames of one closed-loop run around a safety stop.

python experiments/fig3.py [--out results/figures/fig3] [--config configs/table1.toml]
    [--bound 1.0] [--run 3]

The run is run ``--run`` under payload bound ``--bound`` of the study ``--config``,
simulated again alone (:func:`rssm_jax.replay.replay`, the path of ``python -m rssm_jax
show``), so it is the run of that study's runs.csv row. The frames bracket the first stop
after ``--after`` seconds: before it, stopping, stopped, restarting and moving again.
"""

import argparse
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import supervisor  # noqa: E402
from rssm_jax.config import load_config  # noqa: E402
from rssm_jax.plots import fig3_frames  # noqa: E402
from rssm_jax.replay import replay  # noqa: E402


def add_run_arguments(ap):
    """The study run both figures show (the same run as ``rssm_jax show``)."""
    ap.add_argument("--config", default="configs/table1.toml")
    ap.add_argument("--bound", type=float, default=1.0, help="payload bound (kg)")
    ap.add_argument("--run", type=int, default=3, help="run of the study")
    ap.add_argument("--horizon", type=float, default=None, help="simulated s (default: the "
                    "study's)")


def replay_run(args):
    """The replayed run of ``args`` (:class:`rssm_jax.replay.Trace`), with a line on it."""
    t0 = time.perf_counter()
    trace = replay(load_config(args.config), args.bound, args.run, args.horizon)
    r = trace.row
    print(
        f"simulated run {args.run} of {args.config} at {args.bound:g} kg: R-STOPS "
        f"{r['r_stops']}, T-TIME {r['t_time_s']:.2f} s, wall {time.perf_counter() - t0:.1f} s"
    )
    return trace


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
    add_run_arguments(ap)
    ap.add_argument("--cols", type=int, default=6, help="panels per row")
    ap.add_argument("--after", type=float, default=1.0, help="frame the first stop after (s)")
    args = ap.parse_args()
    a = replay_run(args).arrays
    t, mode = a["t"], a["mode"]
    idx = [int(np.clip(np.searchsorted(t, tf - 1e-9), 0, t.size - 1))
           for tf in frame_times(t, mode, args.after)]  # the checks at the frame times
    print(
        fig3_frames(
            t[idx], mode[idx], a["zone_a"][idx], a["zone_b"][idx], a["radii"][idx], a["r_v"],
            a["human_a"][idx], a["human_b"][idx], a["human_r"], args.out, ncols=args.cols,
        )
    )


if __name__ == "__main__":
    main()
