"""Figures (matplotlib, Agg): Fig. 2 (stop laws), Fig. 3 (frames of a run), Fig. 4 (joint 1
of a run), Fig. 5 and Fig. 6 (box plots), and the animation of a replayed run.

Functions take data and a path stem and write ``stem.png`` and ``stem.pdf`` (the
animation: a ``.gif`` or ``.mp4``); they do no physics beyond evaluating the library's
laws.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

__all__ = [
    "animate_run",
    "render_3d",
    "fig5_boxplots",
    "fig6_boxplots",
    "sweep_metrics",
    "sensitivity_table",
    "sensitivity_tornado",
    "fig2_stop_laws",
    "fig3_frames",
    "fig4_joint1",
]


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


def _index(column: str) -> int:
    """The number ending a column name (r_sz_10 after r_sz_9)."""
    return int(column.rsplit("_", 1)[1])


def fig5_boxplots(runs, stem: str) -> list[str]:
    """Fig. 5: per joint, the max |τ| / τ_max of each run under the sampled robots, for
    IA-RNEA planning (Case 1) and nominal planning (Case 2); 1 is the torque limit."""
    cols = sorted((c for c in runs.columns if c.startswith("max_ratio_")), key=_index)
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
    # A few runs far off the scale would flatten every box: clip the axis, name them.
    top = 2.0
    vals = runs[cols].to_numpy()
    if np.nanmax(vals) > top:
        ax.set_ylim(0.0, top)
        for j, c in enumerate(cols):
            hi = runs[c][runs[c] > top]
            if len(hi):
                ax.annotate(
                    f"{len(hi)} above\n(max {hi.max():.1f})",
                    (j + 1, top),
                    xytext=(0, -4),
                    textcoords="offset points",
                    ha="center",
                    va="top",
                    fontsize=7,
                )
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
    zones = sorted((c for c in runs.columns if c.startswith("r_sz_")), key=_index)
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


# (column, label) of the metrics a sweep's figure shows; r_sz is the mean over the zones.
_SWEEP_METRICS = (
    ("ts_ms", "$t_s$ [ms]"),
    ("r_sz", "$r_{sz}$, mean of the zones [m]"),
    ("t_time_s", "T-TIME [s] (finished runs)"),
    ("r_stops", "R-STOPS [no.]"),
    ("min_clearance_m", "min clearance [m]"),
)


def sweep_metrics(runs, axes, stem: str) -> list[str]:
    """A sweep's figure: each metric (rows: t_s, r_sz, T-TIME, R-STOPS, clearance) against
    each swept key and the payload bound (columns). At each value of the key, a dot is
    the mean over every run with that value (all other settings), the bar its 10-90 %
    spread over the runs; thin lines join the means of each setting of the other keys.

    runs: a DataFrame with the columns of a sweep's ``runs.csv``; axes: its swept columns.
    """
    runs = runs.copy()
    runs["r_sz"] = runs[[c for c in runs.columns if c.startswith("r_sz_")]].mean(axis=1)
    runs.loc[~runs["done"], "t_time_s"] = np.nan
    keys = [*axes, "payload_bound_kg"]
    fig, ax = plt.subplots(len(_SWEEP_METRICS), len(keys),
                           figsize=(3.6 * len(keys), 2.4 * len(_SWEEP_METRICS)), squeeze=False)
    for j, key in enumerate(keys):
        values = list(dict.fromkeys(sorted(runs[key].unique())))
        numeric = all(isinstance(v, int | float | np.number) for v in values)
        x = np.asarray(values, float) if numeric else np.arange(len(values))
        others = [k for k in keys if k != key]
        for i, (col, label) in enumerate(_SWEEP_METRICS):
            a = ax[i, j]
            if others:
                for _, g in runs.groupby(others):
                    m = g.groupby(key)[col].mean().reindex(values)
                    a.plot(x, m.to_numpy(), color="0.6", lw=0.7, alpha=0.6)
            g = runs.groupby(key)[col]
            mean = g.mean().reindex(values).to_numpy()
            lo = g.quantile(0.1).reindex(values).to_numpy()
            hi = g.quantile(0.9).reindex(values).to_numpy()
            a.errorbar(x, mean, yerr=[mean - lo, hi - mean], fmt="o-", color="C0", capsize=3)
            if not numeric:
                a.set_xticks(x, [str(v) for v in values], fontsize=7)
            a.grid(alpha=0.3)
            if j == 0:
                a.set_ylabel(label, fontsize=8)
            if i == len(_SWEEP_METRICS) - 1:
                a.set_xlabel("payload bound [kg]" if key == "payload_bound_kg" else key)
    fig.tight_layout()
    return _save(fig, stem)


# The axis and value of a one-at-a-time sweep's baseline row.
BASELINE = "(baseline)"
# (column, label) of the metrics of a one-at-a-time sweep's table and tornado figure.
_SENSITIVITY_METRICS = (
    ("ts_ms", "$t_s$ [ms]"),
    ("r_sz_1", "$r_{sz,1}$ [m]"),
    ("t_time_s", "T-TIME [s]"),
    ("r_stops", "R-STOPS [no.]"),
)


def sensitivity_table(runs, axes, baseline: dict):
    """A one-at-a-time sweep's table: a row per point (``axis``, ``value``; the baseline
    first, axis "(baseline)", then the axes in order), per metric its mean at the lowest
    payload bound (``<m>``), its rise to the highest (``<m>_rise``), both against the
    baseline (``d_<m>``, ``d_<m>_rise``) and the standard errors of those changes
    (``d_<m>_se``, ``d_<m>_rise_se``), each run paired with the baseline's run of the same
    index (the same task for every key but the task sampler's).
    T-TIME is over the runs that finished. runs: a sweep's ``runs.csv`` DataFrame."""
    import pandas as pd

    runs = runs.copy()
    runs.loc[~runs["done"], "t_time_s"] = np.nan
    lo, hi = runs["payload_bound_kg"].min(), runs["payload_bound_kg"].max()
    rows, per_run = [], []
    for point, g in runs.groupby(list(axes), sort=False, dropna=False):
        point = dict(zip(axes, point if isinstance(point, tuple) else (point,), strict=True))
        moved = [k for k in axes if point[k] != baseline[k]]
        row = dict(axis=moved[0] if moved else BASELINE,
                   value=point[moved[0]] if moved else BASELINE)
        # (run,) per metric: its value at the lowest bound and its rise to the highest.
        wide = g.pivot_table(index="run", columns="payload_bound_kg", dropna=False,
                             values=[m for m, _ in _SENSITIVITY_METRICS])
        runs_of = {}
        for m, _ in _SENSITIVITY_METRICS:
            at = g.groupby("payload_bound_kg")[m].mean()
            row[m], row[f"{m}_rise"] = at[lo], at[hi] - at[lo]
            runs_of[m], runs_of[f"{m}_rise"] = wide[(m, lo)], wide[(m, hi)] - wide[(m, lo)]
        rows.append(row)
        per_run.append(runs_of)
    out = pd.DataFrame(rows)
    if not (out["axis"] == BASELINE).any():
        raise ValueError(f"sensitivity_table: no runs at the baseline {baseline}")
    b = int(np.flatnonzero(out["axis"] == BASELINE)[0])
    base = out.iloc[b]
    for m, _ in _SENSITIVITY_METRICS:
        for c in (m, f"{m}_rise"):
            out[f"d_{c}"] = out[c] - base[c]
            out[f"d_{c}_se"] = [_paired_se(r[c], per_run[b][c]) for r in per_run]
    order = out["axis"].map(lambda a: 0 if a == BASELINE else axes.index(a) + 1)
    return out.iloc[np.argsort(order.to_numpy(), kind="stable")].reset_index(drop=True)


def _paired_se(a, b) -> float:
    """The standard error of mean(a - b) over the runs both have (NaN: fewer than 2)."""
    d = (a - b).dropna()
    return float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("nan")


def sensitivity_tornado(table, stem: str) -> list[str]:
    """A tornado figure of :func:`sensitivity_table`: per metric (columns), its level at the
    lowest payload bound (top row) and its rise to the highest (bottom row) against the
    baseline, a bar per swept value with its paired standard error, grouped by key."""
    rows = table[table["axis"] != BASELINE]
    keys = list(dict.fromkeys(rows["axis"]))
    fig, ax = plt.subplots(2, len(_SENSITIVITY_METRICS),
                           figsize=(4.2 * len(_SENSITIVITY_METRICS), 0.5 * len(rows) + 2.5),
                           squeeze=False, sharey=True)
    labels = [f"{r.axis} = {r.value}" for r in rows.itertuples()]
    y = np.arange(len(rows))[::-1]
    colour = [f"C{keys.index(k) % 10}" for k in rows["axis"]]
    for j, (m, label) in enumerate(_SENSITIVITY_METRICS):
        for i, (col, what) in enumerate(((m, "at the lowest bound"), (f"{m}_rise", "rise"))):
            a = ax[i, j]
            a.barh(y, rows[f"d_{col}"], xerr=rows[f"d_{col}_se"].fillna(0.0), color=colour,
                   error_kw=dict(lw=0.8, capsize=2))
            a.axvline(0.0, color="k", lw=0.8)
            a.set_title(f"{label}, {what}", fontsize=9)
            a.grid(axis="x", alpha=0.3)
            a.set_xlabel("change from the baseline", fontsize=8)
    ax[0, 0].set_yticks(y, labels, fontsize=7)
    ax[1, 0].set_yticks(y, labels, fontsize=7)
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


# Supervisor modes (rssm_jax.supervisor), repeated here so plotting imports no jax.
_MODE_NAMES = ("MOVING", "STOPPING", "STOPPED", "RESTARTING", "DONE")
_STOPPING, _STOPPED = 1, 2
_STOP_SHADES = ((_STOPPING, "0.72"), (_STOPPED, "0.88"))


def _stadium(a, b, r, n: int = 24) -> np.ndarray:
    """Outline (2n, 2) of the 2-D capsule of radius r around the segment a-b (2,): the
    top view of a 3-D capsule is the capsule of its projected segment, same radius."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    th = np.arctan2(d[1], d[0]) if np.hypot(*d) > 1e-12 else 0.0
    arc = np.linspace(-np.pi / 2, np.pi / 2, n)
    head_b = b + r * np.stack([np.cos(th + arc), np.sin(th + arc)], -1)
    head_a = a + r * np.stack([np.cos(th + np.pi + arc), np.sin(th + np.pi + arc)], -1)
    return np.concatenate([head_b, head_a])


def fig3_frames(
    times,
    modes,
    zone_a,
    zone_b,
    zone_radii,
    r_v,
    human_a,
    human_b,
    human_radius,
    stem: str,
    ncols: int = 3,
) -> list[str]:
    """Fig. 3: top views (x-y of the robot base frame, m) of frames of one run.

    times (F,) s and modes (F,) int (supervisor modes) of the F frames; zone_a, zone_b
    (F, K, ≥2) the robot's zone segments (m); zone_radii (F, K) r_SZ,k (m), drawn dashed as
    the safety-zone outline; r_v () or (K,) the link radius (m), the filled robot capsules;
    human_a, human_b (F, H, ≥2) and human_radius (F, H) or (H,) the human capsules (m).
    Panels where the robot is STOPPING or STOPPED get a grey background.
    """
    times, modes = np.asarray(times, float), np.asarray(modes, int)
    za, zb = np.asarray(zone_a, float)[..., :2], np.asarray(zone_b, float)[..., :2]
    rz = np.asarray(zone_radii, float)
    ha, hb = np.asarray(human_a, float)[..., :2], np.asarray(human_b, float)[..., :2]
    F, K = za.shape[:2]
    H = ha.shape[1]
    rv = np.broadcast_to(np.asarray(r_v, float), (K,))
    rh = np.broadcast_to(np.asarray(human_radius, float), (F, H))
    # One set of limits for every panel: everything drawn, plus a margin.
    pts = [za - rz[..., None], za + rz[..., None], zb - rz[..., None], zb + rz[..., None]]
    pts += [ha - rh[..., None], ha + rh[..., None], hb - rh[..., None], hb + rh[..., None]]
    pts = np.concatenate([p.reshape(-1, 2) for p in pts] + [np.zeros((1, 2))])
    lo, hi = pts.min(0) - 0.05, pts.max(0) + 0.05
    nrows = -(-F // ncols)
    span = hi - lo
    w = min(3.6, 15.0 / ncols)  # panel width (in): at most 15 in in all
    fig, axs = plt.subplots(
        nrows,
        ncols,
        figsize=(w * ncols, w * nrows * span[1] / span[0] + 0.6 * nrows),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for f, ax in enumerate(axs.flat):
        if f >= F:
            ax.set_visible(False)
            continue
        stopped = modes[f] in (_STOPPING, _STOPPED)
        if stopped:
            ax.set_facecolor("0.85")
        for h in range(H):
            xy = _stadium(ha[f, h], hb[f, h], rh[f, h])
            lab = "human capsules" if h == 0 else None
            ax.fill(*xy.T, color="C4", alpha=0.3, lw=0, label=lab)
            ax.plot(*xy.T, color="C4", lw=0.8)
        for k in range(K):
            xy = _stadium(za[f, k], zb[f, k], rz[f, k])
            lab = f"SZ{k + 1} outline ($r_{{SZ,{k + 1}}}$)"
            ax.plot(*xy.T, color=f"C{k}", ls="--", lw=1.0, label=lab)
            xy = _stadium(za[f, k], zb[f, k], rv[k])
            ax.fill(*xy.T, color=f"C{k}", alpha=0.6, lw=0)
        for k in range(K):
            ax.plot(*np.stack([za[f, k], zb[f, k]]).T, "k-", lw=1.2)
        ax.plot(*np.concatenate([za[f, :1], zb[f]]).T, "k.", ms=4)
        ax.plot(0.0, 0.0, "k+", ms=10, mew=1.5, label="robot base")
        name = _MODE_NAMES[modes[f]] if 0 <= modes[f] < len(_MODE_NAMES) else str(modes[f])
        ax.set_title(f"t = {times[f]:.2f} s, {name}", fontweight="bold" if stopped else None)
        ax.set_aspect("equal")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.grid(alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel("x [m]")
    for ax in axs[:, 0]:
        ax.set_ylabel("y [m]")
    handles, labels = axs.flat[0].get_legend_handles_labels()
    handles.append(plt.Rectangle((0, 0), 1, 1, color="0.5", alpha=0.6))
    labels.append(f"links, filled ($r_v$ = {', '.join(f'{x:g}' for x in np.unique(rv))} m)")
    handles.append(plt.Rectangle((0, 0), 1, 1, color="0.85"))
    labels.append("robot stopping / stopped")
    fig.tight_layout()
    # Below the panels (bbox_inches="tight" keeps it in the file).
    fig.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=4,
        fontsize=9,
        frameon=False,
    )
    return _save(fig, stem)


def _spans(t, mask):
    """(start, end) times of the runs of True in ``mask`` over the samples ``t``."""
    t, mask = np.asarray(t, float), np.asarray(mask, bool)
    if not mask.any():
        return []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(t[a], t[b] + dt) for a, b in zip(starts, ends, strict=True)]


def fig4_joint1(
    t,
    mode,
    q_ref,
    qd_ref,
    t_plant,
    q,
    qd,
    tau_nominal,
    tau_lo,
    tau_hi,
    stem: str,
    tau_max: float | None = None,
    targets=(),
    joint: int = 0,
    zooms: int = 3,
    zoom_window=(-0.03, 0.12),
) -> list[str]:
    """Fig. 4: position, velocity and torque of one joint of one run against time (s).

    t (N,) s, mode (N,) int: the supervisor checks and their modes; q_ref, qd_ref (N,) the
    reference position (rad) and velocity (rad/s) at the checks; t_plant (M,) s with the
    executed q (rad), q̇ (rad/s) and the torques (N m): tau_nominal of the nominal model
    and the interval [tau_lo, tau_hi] over the uncertain parameters, all (M,). tau_max:
    the joint's torque limit (drawn at ±tau_max); targets: times (s) the reference passes
    the task's waypoints (vertical lines). STOPPING and STOPPED spans are shaded. Below the
    three panels, the torque of the first ``zooms`` stops is shown over ``zoom_window``
    (s, from the stop's first check), where the stop's short, steep deceleration makes the
    band visible.
    """
    t, mode = np.asarray(t, float), np.asarray(mode, int)
    tp = np.asarray(t_plant, float)
    tau_nominal, tau_lo, tau_hi = (np.asarray(x, float) for x in (tau_nominal, tau_lo, tau_hi))
    stops = [a for a, _ in _spans(t, mode == _STOPPING)][:zooms]
    nz = len(stops)
    # Three stacked panels sharing the time axis, a spacer row, then one zoom per stop.
    fig = plt.figure(figsize=(9, 10 if nz else 7.5))
    ratios = [1, 1, 1.2, 0.45, 1.1] if nz else [1, 1, 1.2]
    gs = fig.add_gridspec(len(ratios), max(nz, 1), height_ratios=ratios, hspace=0.12)
    ax = [fig.add_subplot(gs[0, :])]
    ax += [fig.add_subplot(gs[k, :], sharex=ax[0]) for k in (1, 2)]
    zax = [fig.add_subplot(gs[4, k]) for k in range(nz)]
    shade = [plt.Rectangle((0, 0), 1, 1, color=color) for _, color in _STOP_SHADES]
    for x in ax + zax:
        for m, color in _STOP_SHADES:
            for a, b in _spans(t, mode == m):
                x.axvspan(a, b, color=color, lw=0, zorder=0)
        for k, tt in enumerate(targets):
            x.axvline(tt, color="k", lw=0.8, label="target points" if k == 0 else None)
    j = joint + 1
    ax[0].plot(t, q_ref, "C0-", lw=2.0, label="reference")
    ax[0].plot(tp, q, "C1--", lw=1.2, label="executed")
    ax[0].set_ylabel(f"$q_{j}$ [rad]")
    ax[1].plot(t, qd_ref, "C0-", lw=2.0, label="reference")
    ax[1].plot(tp, qd, "C1--", lw=1.2, label="executed")
    ax[1].set_ylabel(f"$\\dot q_{j}$ [rad/s]")

    def torque(x, sel=slice(None)):
        x.fill_between(
            tp[sel],
            tau_lo[sel],
            tau_hi[sel],
            color="C0",
            alpha=0.5,
            lw=0,
            label="IA-RNEA bounds",
            zorder=1,
        )
        x.plot(tp[sel], tau_nominal[sel], "k-", lw=1.0, label="nominal", zorder=2)
        if tau_max is not None:
            for s in (1, -1):
                lab = "$\\pm\\tau_{max}$" if s > 0 else None
                x.axhline(s * tau_max, color="C3", ls=":", lw=1.2, label=lab)

    torque(ax[2])
    ax[2].set_ylabel(f"$\\tau_{j}$ [N m]")
    ax[2].set_xlabel("time [s]")
    for x in ax[:2]:
        plt.setp(x.get_xticklabels(), visible=False)
    handles, labels = ax[0].get_legend_handles_labels()
    ax[0].legend(
        handles + shade,
        labels + ["stopping", "stopped"],
        fontsize=8,
        loc="lower center",
        bbox_to_anchor=(0.5, 1.0),
        ncol=5,
        frameon=False,
    )
    handles, labels = ax[2].get_legend_handles_labels()
    keep = [i for i, lab in enumerate(labels) if lab != "target points"]
    ax[2].legend(
        [handles[i] for i in keep],
        [labels[i] for i in keep],
        fontsize=8,
        loc="lower left",
        framealpha=0.9,
    )
    ax[0].set_xlim(t[0], max(t[-1], tp[-1]))
    for x in ax:
        x.grid(alpha=0.3)
    for k, (x, t0) in enumerate(zip(zax, stops, strict=True)):
        lo, hi = t0 + zoom_window[0], t0 + zoom_window[1]
        sel = (tp >= lo) & (tp <= hi)
        torque(x, sel)
        x.set_xlim(lo, hi)
        x.set_title(f"stop at t = {t0:.2f} s", fontsize=9)
        x.set_xlabel("time [s]")
        x.grid(alpha=0.3)
        if k == 0:
            x.set_ylabel(f"$\\tau_{j}$ [N m] (zoom)")
        x.tick_params(labelsize=8)
        x.xaxis.set_major_locator(MaxNLocator(4))
    fig.align_ylabels(ax + zax[:1])
    return _save(fig, stem)


def render_3d(robot, trace: dict, frames, size=(360, 480)) -> np.ndarray:
    """(F, H, W, 3) uint8 images of the robot at the trace's checks ``frames``: MuJoCo's
    renderer on :func:`~rssm_jax.io.to_mjcf` with a capsule per link (radius r_v), the
    safety zones as translucent capsules of radius r_SZ,k and the human's capsules. Needs
    an OpenGL context (``MUJOCO_GL=egl`` on a GPU machine, ``osmesa`` on a CPU); raises
    ValueError saying so where there is none."""
    import mujoco

    from rssm_jax.io import to_mjcf

    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, link_radius=float(trace["r_v"].min())))
    m.vis.global_.offheight, m.vis.global_.offwidth = size
    m.vis.headlight.ambient[:] = 0.45
    m.vis.headlight.diffuse[:] = 0.55
    d = mujoco.MjData(m)
    try:
        renderer = mujoco.Renderer(m, *size)
    except Exception as e:  # no display, no EGL/OSMesa: MuJoCo's GL errors vary
        raise ValueError(
            "the 3-D view needs an OpenGL context: set MUJOCO_GL=egl (GPU machines) or "
            f"MUJOCO_GL=osmesa (Debian: apt install libosmesa6); MuJoCo said: {e}"
        ) from None
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.2, 0.0, 0.2)
    cam.distance, cam.azimuth, cam.elevation = 2.8, 120.0, -25.0

    def capsule(scene, a, b, r, rgba):
        if scene.ngeom >= scene.maxgeom:
            return
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), np.asarray(rgba, np.float32))
        mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, float(r), a, b)
        scene.ngeom += 1

    images = []
    try:
        for f in frames:
            d.qpos[:] = trace["q"][f]
            mujoco.mj_kinematics(m, d)
            renderer.update_scene(d, camera=cam)
            for h in range(trace["human_a"].shape[1]):
                capsule(renderer.scene, trace["human_a"][f, h], trace["human_b"][f, h],
                        trace["human_r"][h], (0.58, 0.4, 0.74, 0.8))
            for k in range(trace["zone_a"].shape[1]):
                rgb = matplotlib.colors.to_rgb(f"C{k}")
                capsule(renderer.scene, trace["zone_a"][f, k], trace["zone_b"][f, k],
                        trace["radii"][f, k], (*rgb, 0.18))
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(images)


_MODE_COLOURS = ("C2", "C3", "C3", "C1", "0.4")


def _view(ax, a, b, radii, r_v, ha, hb, hr, dims, labels):
    """One projection (``dims``, e.g. (0, 1) for x-y) of the zones and the human."""
    ax.cla()
    for h in range(ha.shape[0]):
        xy = _stadium(ha[h, dims], hb[h, dims], hr[h])
        ax.fill(*xy.T, color="C4", alpha=0.3, lw=0, label="human" if h == 0 else None)
    for k in range(a.shape[0]):
        pa, pb = a[k, dims], b[k, dims]
        ax.fill(*_stadium(pa, pb, r_v[k]).T, color=f"C{k}", alpha=0.5, lw=0)
        ax.plot(*_stadium(pa, pb, radii[k]).T, color=f"C{k}", ls="--", lw=1.0,
                label=f"SZ{k + 1} ($r_{{SZ}}$ = {radii[k]:.3f} m)")
    ax.plot(0.0, 0.0, "k+", ms=8)
    ax.set_aspect("equal")
    ax.set(xlabel=f"{labels[0]} [m]", ylabel=f"{labels[1]} [m]")


def animate_run(trace: dict, out: str, every: int | None = None, fps: int = 10,
                title: str = "", robot=None) -> str:
    """An animation of one replayed run (arrays of :class:`rssm_jax.replay.Trace`):
    top (x-y) and side (x-z) views of the robot's zone capsules (filled, radius r_v),
    their safety-zone outlines (dashed, r_SZ,k) and the human's capsules, the supervisor
    state, and below γ̇, t_s, the clearance and per-joint |τ| / τ_max along the
    reference (nominal, solid) against the IA-RNEA bound the stop was sized with
    (shaded; both the largest over each check period). ``every`` checks per frame
    (default: a frame per 0.1 simulated s, at most 300 frames; at 10 fps, real time). A
    ``.gif`` is written with Pillow, ``.mp4`` with ffmpeg (matplotlib's writers).
    With the nominal ``robot`` a third view renders it in 3-D (:func:`render_3d`, which
    needs an OpenGL context). Returns ``out``.
    """
    from matplotlib import animation

    t, mode = trace["t"], trace["mode"].astype(int)
    C = t.size
    dt = float(t[1] - t[0]) if C > 1 else 1.0
    every = every or max(1, round(0.1 / dt), -(-C // 300))
    frames = np.arange(0, C, every)
    za, zb, radii = trace["zone_a"], trace["zone_b"], trace["radii"]
    ha, hb, hr = trace["human_a"], trace["human_b"], trace["human_r"]
    r_v = trace["r_v"]
    n = trace["tau_max"].size

    def per_check(x):  # (C P, n) plant-rate values -> (C, n) their max over each period
        return x[: C * (x.shape[0] // C)].reshape(C, -1, n).max(axis=1)

    ratio = per_check(np.abs(trace["tau_ref"]) / trace["tau_max"])
    bound = per_check(np.maximum(np.abs(trace["tau_lo"]), np.abs(trace["tau_hi"])))
    bound = bound / trace["tau_max"]
    pts = np.concatenate([x.reshape(-1, 3) for x in (za, zb, ha, hb)])
    pad = max(float(np.max(radii)), float(np.max(hr))) + 0.05
    lo, hi = pts.min(0) - pad, pts.max(0) + pad

    images = None if robot is None else render_3d(robot, trace, frames)
    fig = plt.figure(figsize=(12 if images is None else 15, 8.5))
    cols = 4 if images is None else 6
    grid = fig.add_gridspec(3, cols, height_ratios=(2.2, 1, 1))
    top, side = fig.add_subplot(grid[0, :2]), fig.add_subplot(grid[0, 2:4])
    view = None
    if images is not None:
        view = fig.add_subplot(grid[0, 4:])
        view.set_axis_off()
        shown = view.imshow(images[0])
    w = cols // 2
    series = [fig.add_subplot(grid[1 + i // 2, w * (i % 2) : w * (i % 2) + w]) for i in range(4)]
    s_gd, s_ts, s_cl, s_tau = series
    s_gd.plot(t, trace["gamma_dot"], color="k", lw=1)
    s_gd.set(ylabel=r"$\dot\gamma$ [1/s]")
    s_ts.plot(t, 1e3 * trace["ts"], color="C0", lw=1)
    s_ts.set(ylabel="$t_s$ [ms]")
    s_cl.plot(t, trace["clearance"], color="C4", lw=1)
    s_cl.axhline(0.0, color="0.5", lw=0.8)
    s_cl.set(ylabel="clearance [m]", xlabel="t [s]")
    for j in range(n):
        s_tau.fill_between(t, 0, bound[:, j], color=f"C{j}", alpha=0.12, lw=0)
        s_tau.plot(t, ratio[:, j], color=f"C{j}", lw=0.8, label=f"joint {j + 1}")
    s_tau.axhline(1.0, color="k", lw=0.8, ls=":")
    s_tau.set(ylabel=r"$|\tau| / \tau_{max}$", xlabel="t [s]")
    s_tau.legend(fontsize=6, ncol=4, loc="upper right")
    for ax in series:
        for m, shade in _STOP_SHADES:
            on = mode == m
            ax.fill_between(t, 0, 1, where=on, color=shade, alpha=0.5, lw=0,
                            transform=ax.get_xaxis_transform())
    s_gd.text(0.01, 0.97, "grey: stopping (dark), stopped (light)", fontsize=7,
              transform=s_gd.transAxes, va="top")
    cursors = [ax.axvline(t[0], color="r", lw=1) for ax in series]
    fig.tight_layout(rect=(0, 0, 1, 0.95))

    def draw(f):
        if view is not None:
            shown.set_data(images[int(np.searchsorted(frames, f))])
            view.set_title("3-D view")
        _view(top, za[f], zb[f], radii[f], r_v, ha[f], hb[f], hr, [0, 1], "xy")
        top.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), title="top view")
        top.legend(fontsize=7, loc="upper left")
        _view(side, za[f], zb[f], radii[f], r_v, ha[f], hb[f], hr, [0, 2], "xz")
        side.set(xlim=(lo[0], hi[0]), ylim=(lo[2], hi[2]), title="side view")
        for c in cursors:
            c.set_xdata([t[f], t[f]])
        fig.suptitle(
            f"{title}  t = {t[f]:5.2f} s   {_MODE_NAMES[mode[f]]}   "
            f"$t_s$ = {1e3 * trace['ts'][f]:.1f} ms   γ = {trace['gamma'][f]:.3f}",
            color=_MODE_COLOURS[mode[f]],
        )
        return []

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    if out.endswith(".gif"):
        writer = animation.PillowWriter(fps=fps)
    elif out.endswith(".mp4"):
        if not animation.FFMpegWriter.isAvailable():
            plt.close(fig)
            raise ValueError("--out: writing .mp4 needs ffmpeg on the PATH; use .gif")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        plt.close(fig)
        raise ValueError(f"--out: {out!r}: expected a .gif or .mp4 file")
    tmp = out[: -len(".gif")] + ".tmp" + out[-4:]
    anim.save(tmp, writer=writer, dpi=80)
    os.replace(tmp, out)
    plt.close(fig)
    return out
