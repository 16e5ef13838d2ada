"""Fig. 4: joint 1 of one closed-loop run: position, velocity, torque with its IA-RNEA band.

python experiments/fig4.py [--out results/figures/fig4] [--config configs/table1.toml]
    [--bound 1.0] [--run 3]

The run of experiments/fig3.py (run ``--run`` under ``--bound`` of the study ``--config``,
replayed as ``python -m rssm_jax show`` does). The torques are evaluated along the
reference the supervisor planned (q, q̇, q̈ at every 1 kHz step): the nominal model's RNEA
and the IA-RNEA interval over the planning ParamBox, which the stops are sized to keep
inside ±τ_max. Along the executed states the band is wider by the tracking loop's
feedback. Position and velocity: reference at the checks, executed at every plant step.
"""

import argparse

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
from fig3 import add_run_arguments, replay_run  # noqa: E402

from rssm_jax.plots import fig4_joint1  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/figures/fig4")
    add_run_arguments(ap)
    ap.add_argument("--joint", type=int, default=1, help="joint to plot (1-based)")
    args = ap.parse_args()
    j = args.joint - 1
    trace = replay_run(args)
    a = trace.arrays
    t, gamma = a["t"], a["gamma"]
    P = trace.simcfg.supervisor_period  # check k is plant step k P
    q_ref, qd_ref = a["ref_q"][::P, j], a["ref_qd"][::P, j]
    t_plant = trace.simcfg.plant.dt * np.arange(a["plant_q"].shape[0])
    # Target points: when the reference reaches each waypoint (γ = k / W).
    W = trace.inputs.path.waypoints.shape[0] - 1
    reached = [k / W - 1e-12 for k in range(1, W + 1) if gamma[-1] >= k / W - 1e-12]
    targets = [t[np.argmax(gamma >= g)] for g in reached]
    out = fig4_joint1(
        t,
        a["mode"],
        q_ref,
        qd_ref,
        t_plant,
        a["plant_q"][:, j],
        a["plant_qd"][:, j],
        a["tau_ref"][:, j],
        a["tau_lo"][:, j],
        a["tau_hi"][:, j],
        args.out,
        tau_max=float(a["tau_max"][j]),
        targets=targets,
        joint=j,
    )
    print(
        f"max |nominal τ_{args.joint}| {np.abs(a['tau_ref'][:, j]).max():.1f} N m, IA band "
        f"[{a['tau_lo'][:, j].min():.1f}, {a['tau_hi'][:, j].max():.1f}] N m"
    )
    print(out)


if __name__ == "__main__":
    main()
