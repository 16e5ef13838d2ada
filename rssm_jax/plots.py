"""Figures (matplotlib, Agg): Fig. 2 (stop laws) and Fig. 6 (box plots over payload bounds).

Functions take data and a path stem and write ``stem.png`` and ``stem.pdf``; they do no
physics beyond evaluating the library's laws.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["fig5_boxplots", "fig6_boxplots", "fig2_stop_laws"]


def _save(fig, stem: str) -> list[str]:
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    out = []
    for ext in ("png", "pdf"):
        path = f"{stem}.{ext}"
        tmp = f"{stem}.tmp.{ext}"
        fig.savefig(tmp, dpi=150, bbox_inches="tight")
        os.replace(tmp, path)
        out.append(path)
    plt.close(fig)
    return out


def fig5_boxplots(runs, stem: str) -> list[str]:
    """Fig. 5: per joint, the max |τ| / τ_max of each run under the sampled robots, for
    IA-RNEA planning (Case 1) and nominal planning (Case 2); 1 is the torque limit."""
    cols = sorted(c for c in runs.columns if c.startswith("max_ratio_"))
    fig, ax = plt.subplots(figsize=(9, 4))
    cases = [("ia_rnea", "Case 1: IA-RNEA"), ("nominal", "Case 2: nominal")]
    w = 0.38
    for k, (case, label) in enumerate(cases):
        sub = runs[runs["case"] == case]
        pos = np.arange(1, len(cols) + 1) + (k - 0.5) * w
        bp = ax.boxplot(
            [sub[c] for c in cols],
            positions=pos,
            widths=w * 0.9,
            patch_artist=True,
            manage_ticks=False,
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{k}")
        rate = 100.0 * sub["violated"].mean()
        ax.plot([], [], color=f"C{k}", lw=6, label=f"{label} ({rate:.0f} % of runs violate)")
    ax.axhline(1.0, color="k", lw=1, ls="--")
    ax.set_xticks(range(1, len(cols) + 1), [f"joint {j + 1}" for j in range(len(cols))])
    ax.set(ylabel="max |τ| / τ_max under sampled robots")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, stem)


def fig6_boxplots(runs, stem: str) -> list[str]:
    """Fig. 6: t_s (a), r_sz,1..4 (b), T-TIME (c), R-STOPS (d) against the payload bound.

    runs: a DataFrame with the columns of ``runs.csv``.
    """
    bounds = sorted(runs["payload_bound_kg"].unique())
    labels = [f"{b:.2f}" for b in bounds]
    by = [runs[runs["payload_bound_kg"] == b] for b in bounds]
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5))
    ax[0, 0].boxplot([g["ts_ms"] for g in by], tick_labels=labels)
    ax[0, 0].set(title="(a) stop time", ylabel="$t_s$ [ms]")
    zones = sorted(c for c in runs.columns if c.startswith("r_sz_"))
    w = 0.8 / len(zones)
    for k, z in enumerate(zones):
        pos = np.arange(1, len(bounds) + 1) + (k - (len(zones) - 1) / 2) * w
        bp = ax[0, 1].boxplot(
            [g[z] for g in by], positions=pos, widths=w * 0.9, patch_artist=True, manage_ticks=False
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(f"C{k}")
        ax[0, 1].plot([], [], color=f"C{k}", lw=6, label=f"$r_{{sz,{k + 1}}}$")
    ax[0, 1].set_xticks(range(1, len(bounds) + 1), labels)
    ax[0, 1].legend(fontsize=8, ncol=2)
    ax[0, 1].set(title="(b) safety-zone radii", ylabel="$r_{sz}$ [m]")
    ax[1, 0].boxplot([g.loc[g["done"], "t_time_s"] for g in by], tick_labels=labels)
    ax[1, 0].set(title="(c) total task time (finished runs)", ylabel="T-TIME [s]")
    ax[1, 1].boxplot([g["r_stops"] for g in by], tick_labels=labels)
    ax[1, 1].set(title="(d) robot stops", ylabel="R-STOPS [no.]")
    for a in ax.flat:
        a.set_xlabel("bound of the maximum payload [kg]")
        a.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, stem)


def fig2_stop_laws(path, state0, T, t_n: float, stem: str, joint: int = 0) -> list[str]:
    """Fig. 2: joint position, velocity, acceleration of the nominal motion and of the
    path-consistent stops of fifth degree (eq. 3, zero final jerk) and fourth degree
    (final jerk free) from ``state0`` (TimingState at t*) with stop time T (s)."""
    import jax.numpy as jnp

    from rssm_jax.trajectory import TimingState, joint_state, nominal_timing, stop_timing

    t0 = float(state0.gamma) * t_n
    ts = np.linspace(t0 - 0.2 * T, t0 + 1.3 * T, 300)
    tau = np.clip(ts - t0, 0.0, None)
    nominal = [joint_state(path, nominal_timing(jnp.asarray(t), t_n)) for t in ts]
    # Before t* every curve is the nominal motion.
    quintic = [
        nom if t < t0 else joint_state(path, stop_timing(state0, T, jnp.asarray(u)))
        for t, u, nom in zip(ts, tau, nominal, strict=True)
    ]
    # Fourth degree: γ̇(τ) = (1 − s)² (v0 (1 + 2s) + a0 T s) fixes γ̇, γ̈ = 0 at T, jerk free.
    v0, a0 = float(state0.gamma_dot), float(state0.gamma_ddot)
    g0 = float(state0.gamma)
    quartic = []
    for u in tau:
        s = min(u / T, 1.0)
        gd = (1 - s) ** 2 * (v0 * (1 + 2 * s) + a0 * T * s)
        gdd = (1 - s) * (a0 * (1 - 3 * s) - 6 * v0 * s / T)
        g = g0 + T * (v0 * (s - s**3 + s**4 / 2) + a0 * T * (s**2 / 2 - 2 * s**3 / 3 + s**4 / 4))
        quartic.append(
            joint_state(path, TimingState(jnp.asarray(g), jnp.asarray(gd), jnp.asarray(gdd)))
        )
    quartic = [nom if t < t0 else qs for t, qs, nom in zip(ts, quartic, nominal, strict=True)]
    fig, ax = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    names = ("position [rad]", "velocity [rad/s]", "acceleration [rad/s²]")
    for k in range(3):
        for data, lab, st in (
            (nominal, "nominal", "k-"),
            (quintic, "stop, 5th degree", "C0-"),
            (quartic, "stop, 4th degree", "C1--"),
        ):
            ax[k].plot(ts, [float(d[k][joint]) for d in data], st, label=lab)
        ax[k].axvspan(t0, t0 + T, color="0.9")
        ax[k].set_ylabel(f"$q_{joint + 1}$ {names[k]}")
        ax[k].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[-1].set_xlabel("time [s]")
    fig.tight_layout()
    return _save(fig, stem)
