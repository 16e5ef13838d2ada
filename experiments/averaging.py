"""Which averaging makes Table 1's t_s and r_sz columns consistent with eq. 2?

python experiments/averaging.py [--config configs/table1.toml]
    [--runs 3] [--bounds 0.0 1.5] [--set table.key=value ...]

At one check, eq. 2 gives r_SZ,k = r_v + S_r,k + S_s,k + v_h (t_r + t_s) + ξ, so a radius
grows with that check's stop time at least at v_h (S_s grows with t_s too). Means of t_s
and r_SZ over the same checks therefore move at Δr/Δt_s ≳ v_h = 1.6 m/s from one payload
column to another, less only by a shift of the checks' mix (speeds, S_r, S_s). The paper's
Table 1 has ≈ 1.2 m/s. This script simulates the runs ``0 .. runs-1`` of ``--config`` (the
same tasks, robots and human phases as that study's rows: it checks each run's mean t_s
against the library's own metric) at the first and last of ``--bounds``, every check
recorded, and prints for each averaging rule the mean t_s (ms), the mean r_SZ,1 (m) and
Δr_SZ,1/Δt_s (m/s) between the two bounds, then the same ratio from the paper's Table 1.

Per check c of a run (200 Hz, c from 0 to the check that finds the task done), from the
recorded trace ((R, C) arrays): ``mode`` after the check (0 moving, 1 stopping,
2 stopped, 3 restarting, 4 done), ``ts`` (s) and ``radii`` (K,) (m) of the last solve
while moving (held while stopping and stopped). A check is *moving* when the mode before
it is 0 or 3 (the checks the library averages over, ``supervisor.check``); a *stop* is a
moving check after which the mode is 1 (R-STOPS). The zone of a robot at rest is
r_v + v_h (t_r + t_min) + ξ (``safety.rest_radii``; its stop time from rest is t_min).

Rules (t_s | r_SZ):

- ``moving``: both over the moving checks (the library's rule, ``simulate._metrics``)
- ``moving, nominal law``: both over the checks moving on the nominal law (restart ramps out)
- ``r all, rest zone``: t_s over the moving checks | r_SZ over every check, the rest zone
  when not moving
- ``r all, held``: t_s over the moving checks | r_SZ over every check, the last moving
  check's radii held when not moving
- ``all, at rest t_min``: both over every check; not moving, t_s = t_min and the rest zone
- ``t_s all, 0 stopped``: t_s over every check, 0 when not moving | r_SZ over the moving checks
- ``t_s at stops``: t_s of the engaged stops only | r_SZ over the moving checks
- ``both at stops``: both at the engaged stops only

Each rule is taken two ways: ``per-run``, the mean over runs of each run's mean (Table 1's
"means over runs", as ``study.summarise`` does), and ``pooled``, the mean over all checks
of all runs of a bound. Runs on the CPU; keep ``--runs`` small (3 runs at 2 bounds:
a few minutes on two cores, most of it compiling).
"""

import argparse
import dataclasses
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import study  # noqa: E402
from rssm_jax.config import load_config  # noqa: E402
from rssm_jax.supervisor import DONE, MOVING, RESTARTING, STOPPED, STOPPING  # noqa: E402

RULES = (
    "moving",
    "moving, nominal law",
    "r all, rest zone",
    "r all, held",
    "all, at rest t_min",
    "t_s all, 0 stopped",
    "t_s at stops",
    "both at stops",
)


def paper_ratios() -> dict:
    """Δr_SZ,k/Δt_s (m/s) of the paper's Table 1 between 0 kg and each other bound:
    {k: [(bound, ratio), ...]}, k = 1..4."""
    ts = np.asarray(study.PAPER_TABLE1["ts_ms"]) * 1e-3
    out = {}
    for k in range(1, 5):
        r = np.asarray(study.PAPER_TABLE1[f"r_sz_{k}"])
        out[k] = [(b, (r[i] - r[0]) / (ts[i] - ts[0]))
                  for i, b in enumerate(study.PAPER_BOUNDS) if i > 0]
    return out


def run_checks(rec: dict, lane: int) -> dict:
    """One lane's per-check arrays, cut at the check that finds the task done: pre
    (C,) mode before each check, post (C,) after it, ts (C,) s, r1 (C,) m."""
    post = rec["mode"][lane]
    C = int(np.argmax(post == DONE)) + 1 if np.any(post == DONE) else post.size
    post = post[:C]
    pre = np.concatenate([[STOPPED], post[:-1]])
    return dict(pre=pre, post=post, ts=rec["ts"][lane, :C], r1=rec["radii"][lane, :C, 0])


def rule_values(c: dict, rule: str, t_min: float, r_rest: float):
    """(t_s values (s), r_SZ,1 values (m)) of one run's checks under ``rule``."""
    moving = (c["pre"] == MOVING) | (c["pre"] == RESTARTING)
    stops = moving & (c["post"] == STOPPING)
    ts, r1 = c["ts"], c["r1"]
    if rule == "moving":
        return ts[moving], r1[moving]
    if rule == "moving, nominal law":
        m = c["pre"] == MOVING
        return ts[m], r1[m]
    if rule == "r all, rest zone":
        return ts[moving], np.where(moving, r1, r_rest)
    if rule == "r all, held":  # before the first moving check nothing is held: at rest
        return ts[moving], np.where(r1 > 0, r1, r_rest)
    if rule == "all, at rest t_min":
        return np.where(moving, ts, t_min), np.where(moving, r1, r_rest)
    if rule == "t_s all, 0 stopped":
        return np.where(moving, ts, 0.0), r1[moving]
    if rule == "t_s at stops":
        return ts[stops], r1[moving]
    if rule == "both at stops":
        return ts[stops], r1[stops]
    raise ValueError(rule)


def _mean(parts, pooled: bool) -> float:
    parts = [p for p in parts if p.size]
    if not parts:
        return float("nan")
    return float(np.mean(np.concatenate(parts))) if pooled else float(np.mean([p.mean()
                                                                              for p in parts]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/table1.toml")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--bounds", type=float, nargs=2, default=(0.0, 1.5), help="kg")
    ap.add_argument("--set", action="append", default=[], metavar="table.key=value")
    ap.add_argument("--save", default="", help="also write the per-check arrays (.npz)")
    args = ap.parse_args()

    print("paper Table 1, Δr_SZ,k/Δt_s against 0 kg (m/s):")
    for k, rows in paper_ratios().items():
        print(f"  k={k}: " + "  ".join(f"{b:.2f} kg {x:.2f}" for b, x in rows))

    cfg = load_config(args.config, args.set)
    cfg = cfg.replace("study", runs=args.runs, payload_bounds=list(args.bounds))
    robot = cfg.robot()
    simcfg = dataclasses.replace(cfg.sim(robot), record_every=1)
    inputs = study.study_inputs(cfg, robot)  # (bounds x runs,), bound-major
    t0 = time.perf_counter()
    metrics, rec = sim.simulate(inputs, robot, simcfg)
    print(f"simulated {args.runs} runs x {len(args.bounds)} bounds of {args.config} "
          f"{' '.join(args.set)}: wall {time.perf_counter() - t0:.0f} s")

    if args.save:
        np.savez_compressed(args.save, mode=rec["mode"], ts=rec["ts"], radii=rec["radii"],
                            ts_ms=metrics.ts_ms, n_infeasible=metrics.n_infeasible,
                            bounds=np.asarray(args.bounds))
    sf, st = simcfg.safety, simcfg.stop_time
    r_v = float(np.ravel(sf.r_v)[0])
    r_rest = r_v + sf.v_h * (sf.t_r + st.t_min) + sf.xi
    R = args.runs
    table = {}
    for b, bound in enumerate(args.bounds):
        lanes = range(b * R, (b + 1) * R)
        checks = [run_checks(rec, lane) for lane in lanes]
        for lane, c in zip(lanes, checks, strict=True):  # the library's metric, rebuilt
            ts, _ = rule_values(c, "moving", st.t_min, r_rest)
            assert abs(1e3 * ts.mean() - metrics.ts_ms[lane]) < 1e-9, (lane, ts.mean())
        moving = [c["ts"][(c["pre"] == MOVING) | (c["pre"] == RESTARTING)] for c in checks]
        frac = np.mean([m.size / c["pre"].size for m, c in zip(moving, checks, strict=True)])
        at_min = np.mean(np.concatenate(moving) <= st.t_min * (1 + 1e-9))
        print(f"{bound:.2f} kg: T-TIME {np.mean(metrics.t_time_s[lanes]):.2f} s, R-STOPS "
              f"{np.mean(metrics.r_stops[lanes]):.1f}, moving checks {100 * frac:.0f} % "
              f"of a run's ({100 * at_min:.0f} % of them at t_min), rest zone {r_rest:.3f} m")
        for lane, c in zip(lanes, checks, strict=True):
            ts_m, r_m = rule_values(c, "moving", st.t_min, r_rest)
            ts_s, _ = rule_values(c, "t_s at stops", st.t_min, r_rest)
            print(f"  run {lane - b * R}: t_s {1e3 * ts_m.mean():5.1f} ms, r1 {r_m.mean():.4f} m"
                  f" over {ts_m.size} moving checks; stops' t_s (ms) "
                  f"{np.round(1e3 * ts_s, 1).tolist()}; infeasible {metrics.n_infeasible[lane]}")
        for rule in RULES:
            vals = [rule_values(c, rule, st.t_min, r_rest) for c in checks]
            for pooled in (False, True):
                table[rule, pooled, b] = (_mean([v[0] for v in vals], pooled),
                                          _mean([v[1] for v in vals], pooled))

    lo, hi = args.bounds
    print(f"\n{'rule (t_s | r_SZ)':<22} {'mean':<7} {'t_s ' + str(lo):>9} {'t_s ' + str(hi):>9}"
          f" {'r1 ' + str(lo):>8} {'r1 ' + str(hi):>8} {'Δr1/Δt_s':>9}")
    for rule in RULES:
        for pooled in (False, True):
            (t_a, r_a), (t_b, r_b) = table[rule, pooled, 0], table[rule, pooled, 1]
            print(f"{rule:<22} {'pooled' if pooled else 'per-run':<7} {1e3 * t_a:8.1f}ms "
                  f"{1e3 * t_b:8.1f}ms {r_a:7.4f}m {r_b:7.4f}m {(r_b - r_a) / (t_b - t_a):7.2f}")
    p = study.PAPER_TABLE1
    i, j = study.PAPER_BOUNDS.index(lo), study.PAPER_BOUNDS.index(hi)
    ratio = (p["r_sz_1"][j] - p["r_sz_1"][i]) / (1e-3 * (p["ts_ms"][j] - p["ts_ms"][i]))
    print(f"{'paper Table 1':<30} {p['ts_ms'][i]:8.1f}ms {p['ts_ms'][j]:8.1f}ms "
          f"{p['r_sz_1'][i]:7.4f}m {p['r_sz_1'][j]:7.4f}m {ratio:7.2f}")


if __name__ == "__main__":
    main()
