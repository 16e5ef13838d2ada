"""Fig. 4: joint 1 of one closed-loop run: position, velocity, torque with its IA-RNEA band.

python experiments/fig4.py [--out results/figures/fig4] [--run 1] [--seed 0]

The run of experiments/fig3.py (run ``--run`` of the 20-run benchmark batch). The torques
are evaluated along the reference the supervisor planned (q, q̇, q̈ at every 1 kHz step):
the nominal model's RNEA and the IA-RNEA interval over the planning ParamBox (Sect. 4.1
bounds, payload in [0, 1] kg), which the stops are sized to keep inside ±τ_max. Along
the executed states the band is wider by the tracking loop's feedback (joint 1 of run 1
reached ±88.6 N m there). Position and velocity: reference at the checks, executed at
every plant step.
"""

import argparse
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from fig3 import simulate_one  # noqa: E402

from rssm_jax.dynamics import ia_rnea, rnea  # noqa: E402
from rssm_jax.plots import fig4_joint1  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/figures/fig4")
    ap.add_argument("--run", type=int, default=1, help="run of the 20-run batch")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=float, default=13.0, help="simulated s (>= 10)")
    ap.add_argument("--joint", type=int, default=1, help="joint to plot (1-based)")
    args = ap.parse_args()
    j = args.joint - 1
    t0 = time.perf_counter()
    robot, one, cfg, rec, m = simulate_one(args.run, args.seed, horizon=args.horizon)
    print(
        f"simulated run {args.run} (seed {args.seed}): R-STOPS {m['r_stops']}, "
        f"T-TIME {m['t_time_s']:.2f} s, wall {time.perf_counter() - t0:.1f} s"
    )
    t, gamma = rec["t"], rec["gamma"]
    P = cfg.supervisor_period  # check k is plant step k P
    q_ref, qd_ref = rec["ref_q"][::P, j], rec["ref_qd"][::P, j]
    # Torques along the reference the supervisor planned (what IA-RNEA certifies); the
    # executed states add the tracking loop's feedback on top.
    states = [rec[k] for k in ("plant_q", "plant_qd", "plant_qdd")]
    ref = [rec[k] for k in ("ref_q", "ref_qd", "ref_qdd")]
    tau_nom = np.asarray(jax.jit(jax.vmap(lambda *x: rnea(robot, *x)))(*ref))
    band = jax.jit(jax.vmap(lambda *x: ia_rnea(one.model, *x)))(*ref)
    t_plant = cfg.plant.dt * np.arange(states[0].shape[0])
    # Target points: when the reference reaches each waypoint (γ = k / W).
    W = one.path.waypoints.shape[0] - 1
    reached = [k / W - 1e-12 for k in range(1, W + 1) if gamma[-1] >= k / W - 1e-12]
    targets = [t[np.argmax(gamma >= g)] for g in reached]
    out = fig4_joint1(
        t,
        rec["mode"],
        q_ref,
        qd_ref,
        t_plant,
        states[0][:, j],
        states[1][:, j],
        tau_nom[:, j],
        np.asarray(band.lo)[:, j],
        np.asarray(band.hi)[:, j],
        args.out,
        tau_max=float(robot.tau_max[j]),
        targets=targets,
        joint=j,
    )
    print(
        f"max |nominal τ_{args.joint}| {np.abs(tau_nom[:, j]).max():.1f} N m, IA band "
        f"[{np.asarray(band.lo)[:, j].min():.1f}, {np.asarray(band.hi)[:, j].max():.1f}] N m"
    )
    print(out)


if __name__ == "__main__":
    main()
