"""One run of a study, simulated again with every check and plant step recorded.

:func:`replay` rebuilds run ``run`` under payload bound ``bound`` from the study's keys
(its task, true robot and human phase are functions of ``fold_in(seed, run)`` alone, see
:mod:`rssm_jax.study`), simulates it by itself and returns its :class:`Trace`: the
runs.csv row it reproduces and the time series behind it. :func:`check_row` compares
that row with the study's. The trace is saved as ``.npz`` (:meth:`Trace.save`), the
animation drawn by :func:`rssm_jax.plots.animate_run`.

Trace arrays (C checks at ``1 / check_dt`` Hz, S = C · supervisor_period plant steps):

============== ========= ==============================================================
t              (C,)      s, time of each supervisor check
mode           (C,)      supervisor state (0 moving, 1 stopping, 2 stopped,
                         3 restarting, 4 done)
gamma          (C,)      path parameter γ of the reference
gamma_dot      (C,)      γ̇ (1/s)
q, qd          (C, n)    executed joint positions (rad) and velocities (rad/s)
ts             (C,)      stop time t_s of the last solve (s)
radii          (C, K)    safety-zone radii r_SZ,k (m)
clearance      (C,)      min over zones and human capsules of d_kh − (r_v + r_h) (m)
tau            (C, n)    commanded torque at the check (N m)
ref_q .. ref_qdd (S, n)  the reference the controller tracked (rad, rad/s, rad/s²)
plant_q .. plant_qdd (S, n) the executed states of every 1 kHz step
tau_ref        (S, n)    nominal RNEA torque along the reference (N m)
tau_lo, tau_hi (S, n)    the planning model's IA-RNEA bounds along the reference (N m)
tau_max        (n,)      torque limits (N m)
zone_a, zone_b (C, K, 3) the zones' segments (m, base frame)
human_a, human_b (C, H, 3), human_r (H,)  the human's capsules (m)
============== ========= ==============================================================
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp
import numpy as np

from rssm_jax import simulate as sim
from rssm_jax.config import ConfigError, StudyConfig

__all__ = ["Trace", "replay", "check_row"]


@dataclasses.dataclass(frozen=True)
class Trace:
    """A replayed run: ``row`` (its runs.csv row), ``arrays`` (module docstring), the
    nominal ``robot`` and the ``simcfg`` it ran under, and its ``inputs`` (no run axis)."""

    row: dict
    arrays: dict
    robot: object
    simcfg: sim.SimConfig
    inputs: sim.RunInputs

    def save(self, path: str) -> str:
        """Writes the arrays and the row (``row_<key>``) to ``path`` (.npz); returns it."""
        extra = {f"row_{k}": np.asarray(v) for k, v in self.row.items()}
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        np.savez_compressed(path, **self.arrays, **extra)
        return path if path.endswith(".npz") else path + ".npz"


def _check_run(cfg: StudyConfig, bound: float, run: int, point) -> None:
    """Refuses a run, bound or sweep point the study does not have (a ConfigError naming
    the flag)."""
    R, bounds = cfg["study"]["runs"], cfg["study"]["payload_bounds"]
    if (point or {}) not in cfg.points():
        raise ConfigError(f"--set: {point} is not a point of the sweep over {list(cfg.axes)}")
    if not 0 <= run < R:
        raise ConfigError(f"--run: {run} is outside [0, {R - 1}] (study.runs = {R})")
    if not any(abs(bound - b) < 1e-12 for b in bounds):
        raise ConfigError(f"--bound: {bound} is not one of study.payload_bounds {list(bounds)}")


def replay(cfg: StudyConfig, bound: float, run: int, horizon_s: float | None = None,
           point: dict | None = None) -> Trace:
    """Simulates run ``run`` of ``cfg`` under ``bound`` (and sweep ``point``, see
    :meth:`StudyConfig.pinned`) alone, recording everything."""
    from rssm_jax import study
    from rssm_jax.dynamics import ia_rnea, rnea
    from rssm_jax.human import human_capsules
    from rssm_jax.safety import clearance, zone_segments

    _check_run(cfg, bound, run, point)
    robot = cfg.robot()
    inputs = study.run_inputs(cfg, robot, bound, run, point)
    simcfg = cfg.variant(point).sim(robot)
    if horizon_s is not None:
        simcfg = dataclasses.replace(simcfg, horizon_s=horizon_s)
    simcfg = dataclasses.replace(simcfg, record_every=1, record_plant=True)
    metrics, rec = sim.simulate(inputs, robot, simcfg)
    row = study.lane_rows(metrics, [0], [bound], range(run, run + 1), [point or {}])[0]
    rec = {k: np.asarray(v[0]) for k, v in rec.items()}
    one = jax.tree.map(lambda x: x[0], inputs)
    # The trace ends with the task: the check that found it done.
    C = int(np.argmax(rec["mode"] == 4)) + 1 if np.any(rec["mode"] == 4) else rec["t"].size
    P = simcfg.supervisor_period
    rec = {k: v[: C * P] if k.startswith(("plant_", "ref_")) else v[:C] for k, v in rec.items()}
    sf = simcfg.safety
    r_v = jnp.broadcast_to(jnp.asarray(sf.r_v, jnp.float64), (sf.n_zones,))
    geo = jax.jit(jax.vmap(lambda q: zone_segments(robot, sf, q)))
    hum = jax.jit(jax.vmap(lambda t: human_capsules(simcfg.human, t, one.phase)))
    clear = jax.jit(jax.vmap(lambda q, c: jnp.min(clearance(robot, sf, q, r_v, c))))
    ref = [jnp.asarray(rec[k]) for k in ("ref_q", "ref_qd", "ref_qdd")]
    tau_ref = jax.jit(jax.vmap(lambda *x: rnea(robot, *x)))(*ref)
    if isinstance(one.model, type(robot)):  # nominal planning: the point torque is the band
        band_lo = band_hi = tau_ref
    else:
        method = simcfg.stop_time.method
        band = jax.jit(jax.vmap(lambda *x: ia_rnea(one.model, *x, method=method)))(*ref)
        band_lo, band_hi = band.lo, band.hi
    q = jnp.asarray(rec["q"])
    za, zb = geo(q)
    caps = hum(jnp.asarray(rec["t"]))
    arrays = dict(
        rec,
        clearance=np.asarray(clear(q, caps)),
        tau_ref=np.asarray(tau_ref),
        tau_lo=np.asarray(band_lo),
        tau_hi=np.asarray(band_hi),
        tau_max=np.asarray(robot.tau_max),
        zone_a=np.asarray(za),
        zone_b=np.asarray(zb),
        human_a=np.asarray(caps.a),
        human_b=np.asarray(caps.b),
        human_r=np.asarray(caps.radius[0]),
        r_v=np.asarray(r_v),
    )
    return Trace(row, arrays, robot, simcfg, one)


def check_row(row: dict, saved: dict, rtol: float = 1e-9) -> list[str]:
    """The columns where a replayed ``row`` differs from the study's ``saved`` row:
    integers and flags must be equal, floats within ``rtol`` (relative, absolute below
    1), since a run alone on another device rounds differently from its batch."""
    bad = []
    for key, v in row.items():
        if key not in saved:
            continue
        w = saved[key]
        if isinstance(v, str):  # a swept vector's JSON text
            same = v == str(w)
        elif isinstance(v, bool) or isinstance(v, int | np.integer):
            same = bool(v) == bool(w) if isinstance(v, bool) else int(v) == int(w)
        else:
            v, w = float(v), float(w)
            same = (v == w) or (np.isfinite(v) and abs(v - w) <= rtol * max(1.0, abs(w)))
        if not same:
            bad.append(f"{key}: {w!r} in runs.csv, {v!r} replayed")
    return bad
