"""``rssm-jax run|robustness CONFIG [--out DIR] [--runs N] [--chunk-runs N] [--slots N]
[--device cpu|gpu]``; ``rssm-jax show CONFIG --bound B --run I [--out run.gif]``
(``python -m rssm_jax`` is the same).

Compiled chunks are kept in XLA's persistent cache (``RSSM_JAX_CACHE``, default
``~/.cache/rssm_jax/xla``; empty: off), so rerunning or resuming a config compiles less.

``run`` runs (or resumes) a study: Table 1 metrics per payload bound. ``robustness`` runs
the paper's Sect. 4.2 comparison (IA-RNEA against nominal planning, Fig. 5). ``show``
simulates one run of a study again, checks it against the study's runs.csv row when the
results are there, and writes its animation and its trace (``.npz`` beside it).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import logging
import os
import sys
import time

from rssm_jax._xla import use_compile_cache


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="rssm-jax", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name, text in (
        ("run", "run (or resume) a study config"),
        ("robustness", "Case 1 (IA-RNEA) against Case 2 (nominal) planning, Fig. 5"),
    ):
        p = sub.add_parser(name, help=text)
        p.add_argument("config", help="a TOML study config, e.g. configs/table1.toml")
        p.add_argument("--out", default=None, help="results folder (default results/<name>)")
        p.add_argument("--runs", type=int, default=None, help="override study.runs")
        p.add_argument(
            "--chunk-runs",
            type=int,
            default=None,
            help="override study.chunk_runs (runs per resumable chunk; 0: one batch)",
        )
        p.add_argument(
            "--slots",
            type=int,
            default=None,
            help="override study.slots (lanes simulated at once; 0: all on a GPU, 8 per "
            "device on a CPU)",
        )
        p.add_argument("--device", choices=("cpu", "gpu"), default=None)
        if name == "run":
            p.add_argument("--force", action="store_true",
                           help="replace the results of another config in the --out folder")
            p.add_argument("--coordinator", default=os.environ.get("JAX_COORDINATOR_ADDRESS"),
                           metavar="HOST:PORT", help="a job of several processes: process 0's "
                           "address (default $JAX_COORDINATOR_ADDRESS)")
            p.add_argument("--num-processes", type=int,
                           default=_env_int("JAX_NUM_PROCESSES"),
                           help="the job's processes (default $JAX_NUM_PROCESSES)")
            p.add_argument("--process-id", type=int, default=_env_int("JAX_PROCESS_ID"),
                           help="this process, 0 .. N-1 (default $JAX_PROCESS_ID)")
            p.add_argument("--distributed", action="store_true",
                           help="a job of several processes found by JAX (Slurm, Open MPI)")
        if name == "robustness":
            p.add_argument("--robots", type=int, default=100, help="sampled robots per run")
    p = sub.add_parser("show", help="animate one run of a study and save its trace")
    p.add_argument("config", help="the study's TOML config")
    p.add_argument("--bound", type=float, required=True, help="its payload bound (kg)")
    p.add_argument("--run", type=int, required=True, help="its run number (runs.csv 'run')")
    p.add_argument("--out", default=None,
                   help="animation (.gif, or .mp4 with ffmpeg); default "
                   "results/<name>/show/[<swept key>_<value>_...]bound_<B>_run_<I>.gif")
    p.add_argument("--results", default=None,
                   help="the study's results folder to check against (default results/<name>)")
    p.add_argument("--every", type=int, default=None, help="checks per frame (default: "
                   "at most 300 frames)")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--view3d", action="store_true", help="add a 3-D view rendered by "
                   "MuJoCo (needs MUJOCO_GL=egl or osmesa)")
    for p in sub.choices.values():
        p.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                       help="override a config key (repeatable), e.g. human.speed=1.3 or "
                       "'sweep.safety.reaction_time=[0.005,0.01]'; with show, pins a sweep's "
                       "key to one of its values")
    args = ap.parse_args(argv)

    # Validate before jax starts: a bad config fails in a second and writes nothing.
    from rssm_jax.config import ConfigError, load_config

    try:
        if args.cmd == "show":
            cfg, args.point = _pinned(args.config, args.set)
        else:
            cfg = load_config(args.config, args.set)
        for key in ("runs", "chunk_runs", "slots"):
            if getattr(args, key, None) is not None:
                cfg = cfg.replace("study", **{key: getattr(args, key)})
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from rssm_jax import configure_cpu

    configure_cpu()  # XLA reads its flags once, when jax is imported
    import jax

    jax.config.update("jax_enable_x64", True)
    try:
        _join(args)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    # XLA's persistent cache lets a rerun of a config skip the chunk's compile;
    # RSSM_JAX_CACHE="" turns it off.
    use_compile_cache()
    # The devices' clients start (a second or more on a GPU, with the GIL released) while
    # the study's modules import. A client's failure is raised here, since jax would then
    # serve the platforms started before it and a GPU run would quietly become a CPU one.
    clients = concurrent.futures.ThreadPoolExecutor(1)
    started = clients.submit(jax.devices)
    clients.shutdown(wait=False)
    from rssm_jax import processes
    from rssm_jax.study import run_robustness, run_study

    started.result()
    devices = None
    if getattr(args, "device", None) is not None:
        try:
            devices = jax.local_devices(backend=args.device)
        except RuntimeError as e:
            print(f"error: --device {args.device}: {e}", file=sys.stderr)
            return 2

    def check():  # combinations of keys that each pass alone (v_h below speed, ...)
        robot = cfg.robot()
        for point in cfg.points():
            try:
                cfg.variant(point).sim(robot)
                cfg.variant(point).task(robot)
            except ConfigError as e:
                raise ConfigError(f"sweep point {point}: {e}" if point else str(e)) from None
        if args.cmd == "robustness" and cfg.axes:
            raise ConfigError("[sweep]: robustness runs one setting; remove the [sweep] table")

    try:  # every process of a job, so that none waits for one that stopped
        processes.together(check, ConfigError)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.cmd == "show":
        return _show(cfg, args)

    t0 = time.perf_counter()

    def say(line):
        print(f"[{time.perf_counter() - t0:7.1f} s] {line}", flush=True)

    try:
        if args.cmd == "robustness":
            if not 1 <= args.robots <= 100000:
                raise ConfigError(f"--robots: {args.robots} is outside [1, 100000]")
            prov = run_robustness(cfg, args.out, args.robots, devices=devices, progress=say)
        else:
            prov = run_study(cfg, args.out, devices=devices, progress=say, force=args.force)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    say(f"done: {prov['study']} on {prov['device']}, wall {prov['wall_s']} s")
    return 0


def _env_int(name: str):
    """An integer variable's value (None when unset or not an integer: the flag's check
    then names it)."""
    value = os.environ.get(name, "")
    return int(value) if value.strip().lstrip("-").isdigit() else None


def _join(args) -> None:
    """Joins a job of several processes when ``run``'s flags (or their variables) ask."""
    n, pid, coord = (getattr(args, k, None) for k in ("num_processes", "process_id",
                                                       "coordinator"))
    from rssm_jax.config import ConfigError
    from rssm_jax.processes import initialize

    explicit = n is not None or pid is not None
    if getattr(args, "distributed", False):
        if explicit:
            raise ConfigError("--distributed: JAX finds the job itself; give it without "
                              "--num-processes and --process-id")
        try:
            initialize(None, None, None, auto=True)
        except (ValueError, RuntimeError) as e:
            raise ConfigError(f"--distributed: {e}") from None
        return
    if n is None and pid is None or n == 1 and pid in (None, 0):
        return
    if n is None:
        raise ConfigError(f"--process-id {pid}: needs --num-processes (or JAX_NUM_PROCESSES)")
    if not 1 <= n <= 4096:
        raise ConfigError(f"--num-processes: {n} is outside [1, 4096]")
    if pid is None or not 0 <= pid < n:
        raise ConfigError(f"--process-id: required with --num-processes {n}, in [0, {n - 1}]"
                          + ("" if pid is None else f"; got {pid}"))
    if not coord or ":" not in coord:
        raise ConfigError(f"--coordinator: required with --num-processes {n}: process 0's "
                          "HOST:PORT" + ("" if not coord else f"; got {coord!r}"))
    try:
        initialize(coord, n, pid)
    except (ValueError, RuntimeError) as e:
        raise ConfigError(f"--coordinator {coord}: {e}") from None


def _pinned(path, sets):
    """``show``'s config and sweep point: a ``--set`` of a swept key pins it to one of its
    values (every axis needs one); the others override as in ``run``."""
    from rssm_jax.config import load_config

    axes = load_config(path, [s for s in sets if s.startswith("sweep.")]).axes
    pins = [s for s in sets if s.partition("=")[0].strip() in axes]
    cfg = load_config(path, [s for s in sets if s not in pins])
    return cfg, cfg.pinned(pins)


def _show(cfg, args) -> int:
    """``show``: replay, check against runs.csv, animate, save the trace."""
    import pandas as pd

    from rssm_jax.config import ConfigError
    from rssm_jax.plots import animate_run
    from rssm_jax.replay import check_row, replay

    t0 = time.perf_counter()
    tag = "".join(f"{k}_{v}_" for k, v in args.point.items()).replace(" ", "")
    stem = f"{tag}bound_{args.bound:g}_run_{args.run}"
    out = args.out or os.path.join("results", cfg.name, "show", f"{stem}.gif")
    if not out.endswith((".gif", ".mp4")):
        print(f"error: --out: {out!r}: expected a .gif or .mp4 file", file=sys.stderr)
        return 2
    try:
        trace = replay(cfg, args.bound, args.run, point=args.point)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t_sim = time.perf_counter() - t0
    row = trace.row
    print(
        f"run {args.run} at {args.bound:g} kg: t_s {row['ts_ms']:.2f} ms, T-TIME "
        f"{row['t_time_s']:.2f} s, R-STOPS {row['r_stops']}, min clearance "
        f"{row['min_clearance_m']:.3f} m, done {row['done']} (simulated in {t_sim:.1f} s)"
    )
    runs_csv = os.path.join(args.results or os.path.join("results", cfg.name), "runs.csv")
    status = 0
    if os.path.isfile(runs_csv):
        df = pd.read_csv(runs_csv)
        pick = (abs(df["payload_bound_kg"] - args.bound) < 1e-12) & (df["run"] == args.run)
        for key in cfg.axes:  # the sweep point's columns
            pick &= df[key].astype(str) == str(row[key]) if key in df else False
        hit = df[pick]
        if hit.empty:
            print(f"{runs_csv} has no row for this run; nothing to check against")
        else:
            bad = check_row(row, hit.iloc[0].to_dict())
            if bad:
                print(f"the replay differs from {runs_csv}:\n  " + "\n  ".join(bad),
                      file=sys.stderr)
                status = 1
            else:
                print(f"matches its row of {runs_csv} ({len(row)} columns)")
    else:
        print(f"no {runs_csv}: nothing to check against")
    npz = trace.save(os.path.splitext(out)[0] + ".npz")
    title = f"{cfg.name}: run {args.run}, payload ≤ {args.bound:g} kg" + "".join(
        f", {k} = {v}" for k, v in args.point.items())
    try:
        animate_run(trace.arrays, out, every=args.every, fps=args.fps, title=title,
                    robot=trace.robot if args.view3d else None)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({os.path.getsize(out) / 1e6:.1f} MB) and {npz} "
          f"({time.perf_counter() - t0:.1f} s)")
    return status


def entry(argv=None) -> None:
    """The console script and ``python -m rssm_jax``: :func:`main`, then the process ends
    without tearing down XLA's backends, since every result is written and closed by then
    and jax's exit hook spends seconds freeing a study's compiled programs and buffers."""
    rc = main(argv)
    sys.stdout.flush()
    sys.stderr.flush()
    if "jax" in sys.modules:
        import jax

        if jax.distributed.is_initialized():  # the job's other processes wait for it
            jax.distributed.shutdown()
    logging.shutdown()
    os._exit(rc)


if __name__ == "__main__":
    entry()
