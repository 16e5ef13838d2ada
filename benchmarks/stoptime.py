"""Stop-time solver benchmark: our grid + secant-slope Newton steps against SLSQP(10).

On the same random tasks and states (Panda, Sect. 4.1 uncertainty, payload in [0, 1] kg):

- our solver (``samples`` mode) against ``scipy.optimize.minimize(method="SLSQP",
  options={"maxiter": 10})`` started from t_wc on the same margin (constraint m(T) <= 0,
  bounds [t_min, t_wc], objective eq. 9; jitted margin and derivative as callbacks):
  infeasible share, T difference, wall time per solve;
- the gap to the smallest feasible T of a dense scan (0.25 ms steps);
- single-state jitted latency and batched throughput at a few batch sizes;
- ``continuous`` mode against ``samples``: stop-time increase, and the torque of >= 1000
  robots sampled in the box at 1 kHz along the stops of each mode and of the nominal model
  (the paper's Case 2).

Prints Markdown and writes nothing.

    python benchmarks/stoptime.py                       # CPU defaults (a few minutes)
    python benchmarks/stoptime.py --sizes 1,1000,10000,100000   # a GPU
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

from rssm_jax.dynamics import rnea  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box, sample_params  # noqa: E402
from rssm_jax.stoptime import StopTimeConfig, stop_margin, stop_objective, stop_time  # noqa: E402
from rssm_jax.trajectory import (  # noqa: E402
    joint_state,
    nominal_timing,
    restart_timing,
    sample_task,
    stop_timing,
)


def _take(tree, idx):
    return jax.tree_util.tree_map(lambda x: x[idx], tree)


def _stack(trees):
    return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *trees)


def _block(x):
    return jax.block_until_ready(x)


def _median_time(f, *args, reps=5):
    _block(f(*args))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        _block(f(*args))
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def make_states(robot, box, n_states, n_tasks, seed):
    """n_states (path, state) pairs on n_tasks random tasks; every 4th state mid-restart."""
    keys = jax.random.split(jax.random.PRNGKey(seed), n_tasks)
    draw = jax.jit(jax.vmap(lambda k: sample_task(k, robot, box)))(keys)
    valid = np.nonzero(np.asarray(draw.valid))[0]
    tasks = _take(draw.path, valid)
    rng = np.random.default_rng(seed)
    idx = np.arange(n_states) % len(valid)
    t_n = float(tasks.duration[0])
    states = []
    for i in range(n_states):
        if i % 4 == 3:
            states.append(restart_timing(rng.uniform(0, 0.9), rng.uniform(0.05, 0.45), t_n, 0.5))
        else:
            states.append(nominal_timing(rng.uniform(0.0, t_n), t_n))
    return _take(tasks, idx), _stack(states), len(valid)


def solver(cfg):
    return jax.jit(jax.vmap(lambda m, p, s, tp: stop_time(m, p, s, tp, cfg),
                            in_axes=(None, 0, 0, 0)))


def dense_scan_gap(box, paths, states, res, cfg):
    Ts = jnp.arange(cfg.t_min, cfg.t_wc + 1e-12, 0.25e-3)
    per_T = jax.vmap(lambda p, s, T: stop_margin(box, p, s, T, cfg), in_axes=(0, 0, None))
    scan = jax.jit(lambda p, s: jax.lax.map(lambda T: per_T(p, s, T), Ts).T)
    m = np.asarray(scan(paths, states))
    feas = m <= 0
    any_f = feas.any(axis=1)
    t_scan = np.where(any_f, np.asarray(Ts)[np.argmax(feas, axis=1)], np.nan)
    ok = any_f & np.asarray(res.feasible)
    gap = np.asarray(res.ts)[ok] - t_scan[ok]
    return dict(
        n=len(m), gap_abs_max=float(np.max(np.abs(gap))), gap_abs_mean=float(np.mean(np.abs(gap))),
        gap_mean=float(np.mean(gap)), ours_infeasible_scan_feasible=int(np.sum(any_f & ~np.asarray(
            res.feasible))), scan_infeasible=int(np.sum(~any_f)),
    )


def slsqp(box, paths, states, ts_prev, cfg):
    """SLSQP(10) per state from t_wc on eq. 9 with m(T) <= 0, jitted callbacks."""
    m_f = jax.jit(lambda p, s, T: stop_margin(box, p, s, T, cfg))
    m_g = jax.jit(jax.grad(lambda p, s, T: stop_margin(box, p, s, T, cfg), argnums=2))
    p0, s0 = _take(paths, 0), _take(states, 0)
    _block(m_f(p0, s0, 0.1))
    _block(m_g(p0, s0, 0.1))
    out_t, out_m, wall, nit = [], [], [], []
    for i in range(int(states.gamma.shape[0])):
        p, s, tp = _take(paths, i), _take(states, i), float(ts_prev[i])
        obj = lambda x, tp=tp: float(stop_objective(x[0], tp, cfg))
        jac = lambda x, tp=tp: np.array([cfg.w0 + cfg.w1 * np.sign(x[0] - tp)])
        con = dict(type="ineq", fun=lambda x, p=p, s=s: np.array([-float(m_f(p, s, x[0]))]),
                   jac=lambda x, p=p, s=s: np.array([[-float(m_g(p, s, x[0]))]]))
        t = time.perf_counter()
        r = scipy.optimize.minimize(obj, np.array([cfg.t_wc]), jac=jac, method="SLSQP",
                                    bounds=[(cfg.t_min, cfg.t_wc)], constraints=[con],
                                    options={"maxiter": 10})
        wall.append(time.perf_counter() - t)
        T = float(np.clip(r.x[0], cfg.t_min, cfg.t_wc))
        out_t.append(T)
        out_m.append(float(m_f(p, s, T)))
        nit.append(int(r.nit))
    return np.asarray(out_t), np.asarray(out_m), np.asarray(wall), np.asarray(nit)


def kilohertz_check(robots, tau_max, paths, states, ts, feasible, n_pts):
    """Worst |τ| / τ_max over robots and 1 kHz instants of each feasible stop (nan else).

    ``n_pts`` instants τ_j = j ms are taken, clipped at each stop's end (so every stop is
    covered to its end when n_pts >= ts / 1 ms + 1).
    """
    steps = jnp.arange(n_pts) * 1e-3
    torques = jax.vmap(jax.vmap(rnea, in_axes=(None, 0, 0, 0)), in_axes=(0, None, None, None))

    def worst(args):
        p, s, T = args
        taus = jnp.minimum(steps, T)
        q, qd, qdd = jax.vmap(lambda t: joint_state(p, stop_timing(s, T, t)))(taus)
        return jnp.max(jnp.abs(torques(robots, q, qd, qdd)) / tau_max)

    out = jax.jit(lambda p, s, t: jax.lax.map(worst, (p, s, t)))(paths, states, jnp.asarray(ts))
    return np.where(feasible, np.asarray(out), np.nan)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=1000)
    ap.add_argument("--tasks", type=int, default=50)
    ap.add_argument("--scan-states", type=int, default=200)
    ap.add_argument("--slsqp-states", type=int, default=None, help="default: all states")
    ap.add_argument("--cont-states", type=int, default=100)
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--sizes", default="1,16,128,1000")
    ap.add_argument("--lax-map", action="store_true",
                    help="evaluate the candidates with lax.map instead of vmap")
    ap.add_argument("--direct", action="store_true",
                    help="also continuous mode with corners=False (eq. 4 in plain intervals)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    dev = jax.devices()[0]
    robot = panda()
    box = param_box(robot, Uncertainty(payload_mass=(0.0, 1.0)))
    cfg = StopTimeConfig(vectorize=not args.lax_map)
    cont = StopTimeConfig(mode="continuous", vectorize=not args.lax_map)
    paths, states, n_tasks = make_states(robot, box, args.states, args.tasks, args.seed)
    S = args.states
    ts_prev = jnp.full((S,), cfg.t_wc)

    print("# Stop-time solver benchmark\n")
    print(f"- device: {dev.platform} / {dev.device_kind} ({len(jax.devices())} device(s)); "
          f"host {platform.machine()} {os.cpu_count()} CPUs")
    print(f"- jax {jax.__version__}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, float64")
    print(f"- Panda, Uncertainty(Sect. 4.1, payload 0-1 kg), {S} states on {n_tasks} random "
          f"tasks (every 4th mid-restart), ts_prev = t_wc")
    print(f"- config: {cfg}\n")

    # Ours, batched over all states.
    solve = solver(cfg)
    t0 = time.perf_counter()
    res = _block(solve(box, paths, states, ts_prev))
    t_first = time.perf_counter() - t0
    t_batch = _median_time(solve, box, paths, states, ts_prev, reps=3)
    ts = np.asarray(res.ts)
    feas = np.asarray(res.feasible)

    if args.slsqp_states == 0 or args.scan_states == 0:
        print(f"- ours on {S} states: {int(np.sum(~feas))} infeasible, mean T "
              f"{np.mean(ts[feas]) * 1e3:.2f} ms, {t_batch / S * 1e3:.4f} ms per solve batched; "
              f"first call (compile + run) {t_first:.1f} s (SLSQP and scan skipped)\n")
    else:
        # Dense scan.
        n_scan = min(args.scan_states, S)
        sc = dense_scan_gap(box, _take(paths, slice(0, n_scan)), _take(states, slice(0, n_scan)),
                            _take(res, slice(0, n_scan)), cfg)

        # SLSQP(10).
        n_sl = S if args.slsqp_states is None else min(args.slsqp_states, S)
        sl_t, sl_m, sl_wall, sl_nit = slsqp(box, _take(paths, slice(0, n_sl)),
                                            _take(states, slice(0, n_sl)), np.asarray(ts_prev), cfg)
        ours_f = feas[:n_sl]
        sl_f = sl_m <= 0.0
        sl_near = sl_m <= 1e-6  # within 1e-6 of τ_max: SLSQP's own constraint tolerance
        both = ours_f & sl_near
        diff = sl_t[both] - ts[:n_sl][both]
        miss = ours_f & ~sl_f

        print("## Ours vs SLSQP(10) on the same margin\n")
        print("| solver | states | infeasible (m > 0) | share | m > 1e-6 | share | "
              "wall per solve |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        print(f"| grid {cfg.grid} + Newton {cfg.newton_iters} (batched {S}) | {S} | "
              f"{int(np.sum(~feas))} | {np.mean(~feas):.1%} | {int(np.sum(~feas))} | "
              f"{np.mean(~feas):.1%} | {t_batch / S * 1e3:.3f} ms |")
        print(f"| SLSQP maxiter=10 from t_wc | {n_sl} | {int(np.sum(~sl_f))} | "
              f"{np.mean(~sl_f):.1%} | {int(np.sum(~sl_near))} | {np.mean(~sl_near):.1%} | "
              f"{np.mean(sl_wall) * 1e3:.2f} ms |")
        print()
        med_miss = float(np.median(sl_m[miss])) if np.any(miss) else float("nan")
        max_miss = float(np.max(sl_m[miss])) if np.any(miss) else float("nan")
        print(f"- where ours is feasible and SLSQP within 1e-6 ({int(both.sum())} states): mean T "
              f"ours {np.mean(ts[:n_sl][both]) * 1e3:.2f} ms, "
              f"SLSQP {np.mean(sl_t[both]) * 1e3:.2f} ms;"
              f" SLSQP − ours mean {np.mean(diff) * 1e3:+.3f} ms "
              f"({np.mean(diff / ts[:n_sl][both]):+.2%}), worst {np.max(diff) * 1e3:+.2f} ms, "
              f"best {np.min(diff) * 1e3:+.3f} ms")
        print(f"- SLSQP iterations mean {np.mean(sl_nit):.1f}, at the cap of 10: "
              f"{np.mean(sl_nit >= 10):.0%}; SLSQP infeasible where ours is feasible: "
              f"{int(miss.sum())}"
              f" (median margin there {med_miss:.1e}, max {max_miss:.1e})")
        print(f"- ours: first call (compile + run) {t_first:.1f} s; Newton evaluations per solve "
              f"mean {np.mean(np.asarray(res.iters)):.2f}")
        print(f"- dense scan (0.25 ms steps, first {sc['n']} states): |T − T_scan| max "
              f"{sc['gap_abs_max'] * 1e3:.3f} ms, mean {sc['gap_abs_mean'] * 1e3:.3f} ms "
              f"(signed mean "
              f"{sc['gap_mean'] * 1e3:+.3f} ms); scan feasible but ours not: "
              f"{sc['ours_infeasible_scan_feasible']}; nothing feasible on the scan: "
              f"{sc['scan_infeasible']}\n")

    # Latency and throughput.
    print("## Latency and throughput (samples mode)\n")
    one = jax.jit(lambda p, s, tp: stop_time(box, p, s, tp, cfg))
    p0, s0 = _take(paths, 0), _take(states, 0)
    lat = []
    _block(one(p0, s0, cfg.t_wc))
    for i in range(min(S, 50)):
        p, s = _take(paths, i), _take(states, i)
        t = time.perf_counter()
        _block(one(p, s, cfg.t_wc))
        lat.append(time.perf_counter() - t)
    print(f"- single state, jitted, {dev.platform}: median {np.median(lat) * 1e3:.3f} ms, "
          f"p90 {np.percentile(lat, 90) * 1e3:.3f} ms (goal < 0.5 ms on the CPU)\n")
    # The same solves looped with lax.map instead of vmapped, the batch's solves one at a
    # time.
    seq = jax.jit(lambda m, p, s, tp: jax.lax.map(
        lambda a: stop_time(m, a[0], a[1], a[2], cfg), (p, s, tp)))
    print("| batch | vmap: wall per batch | vmap: solves/s | lax.map: wall per batch | "
          "lax.map: solves/s |")
    print("| --- | --- | --- | --- | --- |")
    for b in [int(x) for x in args.sizes.split(",")]:
        idx = np.arange(b) % S
        pb, sb = _take(paths, idx), _take(states, idx)
        tpb = jnp.full((b,), cfg.t_wc)
        try:
            w = _median_time(solve, box, pb, sb, tpb, reps=3)
        except Exception as e:  # XLA's RESOURCE_EXHAUSTED: report the size, go on
            print(f"| {b} | {type(e).__name__}: {str(e).splitlines()[0][:80]} | – | – | – |")
            continue
        if dev.platform == "cpu":
            w2 = _median_time(seq, box, pb, sb, tpb, reps=3)
            loop = f"{w2 * 1e3:.2f} ms | {b / w2:,.0f}"
        else:  # a loop of 10^5 small solves is no way to use an accelerator
            loop = "– | –"
        print(f"| {b} | {w * 1e3:.2f} ms | {b / w:,.0f} | {loop} |")
    print()

    if args.cont_states == 0:
        return
    # Continuous vs samples, and the 1 kHz check with sampled robots.
    C = min(args.cont_states, S)
    pc, stc = _take(paths, slice(0, C)), _take(states, slice(0, C))
    tpc = jnp.full((C,), cfg.t_wc)
    solve_c = solver(cont)
    t0 = time.perf_counter()
    rc = _block(solve_c(box, pc, stc, tpc))
    t_c_first = time.perf_counter() - t0
    t_c = _median_time(solve_c, box, pc, stc, tpc, reps=1)
    rn = _block(solver(cfg)(robot, pc, stc, tpc))
    ts_s, f_s = ts[:C], feas[:C]
    ts_c, f_c = np.asarray(rc.ts), np.asarray(rc.feasible)
    ts_n, f_n = np.asarray(rn.ts), np.asarray(rn.feasible)
    bothc = f_s & f_c
    inc = ts_c[bothc] / ts_s[bothc] - 1.0
    robots = jax.jit(jax.vmap(lambda k: sample_params(k, box)))(
        jax.random.split(jax.random.PRNGKey(args.seed + 1), args.robots))
    t_all = np.concatenate([ts_s[f_s], ts_c[f_c], ts_n[f_n], [0.0]])
    n_pts = int(np.floor(t_all.max() / 1e-3)) + 2
    w_s, w_c, w_n = (kilohertz_check(robots, robot.tau_max, pc, stc, t, f, n_pts)
                     for t, f in ((ts_s, f_s), (ts_c, f_c), (ts_n, f_n)))

    def row(name, t, f, w, per):
        viol = np.nansum(w > 1.0)
        print(f"| {name} | {int(np.sum(~f))} | {np.mean(t[f]) * 1e3:.2f} ms | "
              f"{np.median(t[f]) * 1e3:.2f} ms | {int(viol)} / {int(np.sum(f))} | "
              f"{np.nanmax(w):.3f} | {per} |")

    print(f"## Modes on the first {C} states; torque of {args.robots} sampled robots at 1 kHz\n")
    print("| mode / model | infeasible | mean T | median T | stops with a violation | "
          "worst |τ|/τ_max | wall per solve |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    row("samples, ParamBox (Case 1)", ts_s, f_s, w_s, f"{t_batch / S * 1e3:.2f} ms")
    row("continuous, ParamBox (certificate)", ts_c, f_c, w_c, f"{t_c / C * 1e3:.2f} ms")
    row("samples, nominal RobotModel (Case 2)", ts_n, f_n, w_n, "")
    if args.direct:
        direct = StopTimeConfig(mode="continuous", corners=False, vectorize=not args.lax_map)
        solve_d = solver(direct)
        rd = _block(solve_d(box, pc, stc, tpc))
        t_d = _median_time(solve_d, box, pc, stc, tpc, reps=1)
        ts_d, f_d = np.asarray(rd.ts), np.asarray(rd.feasible)
        n_d = int(np.floor(np.max(ts_d[f_d], initial=0.0) / 1e-3)) + 2
        w_d = kilohertz_check(robots, robot.tau_max, pc, stc, ts_d, f_d, n_d)
        row("continuous, corners=False", ts_d, f_d, w_d, f"{t_d / C * 1e3:.2f} ms")
        bd = f_s & f_d
        inc_d = ts_d[bd] / ts_s[bd] - 1.0
    print()
    if args.direct:
        print(f"- corners=False / samples − 1 where both feasible ({int(bd.sum())}): mean "
              f"{np.mean(inc_d):+.1%}, median {np.median(inc_d):+.1%}, max {np.max(inc_d):+.1%}")
    print(f"- continuous / samples − 1 where both feasible ({int(bothc.sum())}): mean "
          f"{np.mean(inc):+.1%}, median {np.median(inc):+.1%}, max {np.max(inc):+.1%}; "
          f"continuous first call (compile + run) {t_c_first:.1f} s")


if __name__ == "__main__":
    main()
