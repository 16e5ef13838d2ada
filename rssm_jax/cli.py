"""``rssm-jax run|robustness CONFIG [--out DIR] [--runs N] [--chunk-runs N] [--slots N]
[--device cpu|gpu]`` (``python -m rssm_jax`` is the same).

Compiled chunks are kept in XLA's persistent cache (``RSSM_JAX_CACHE``, default
``~/.cache/rssm_jax/xla``; empty: off), so rerunning or resuming a config compiles less.

``run`` runs (or resumes) a study: Table 1 metrics per payload bound. ``robustness`` runs
the paper's Sect. 4.2 comparison (IA-RNEA against nominal planning, Fig. 5).
"""

from __future__ import annotations

import argparse
import os
import sys
import time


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
        if name == "robustness":
            p.add_argument("--robots", type=int, default=100, help="sampled robots per run")
    args = ap.parse_args(argv)

    # Validate before jax starts: a bad config fails in a second and writes nothing.
    from rssm_jax.config import ConfigError, load_config

    try:
        cfg = load_config(args.config)
        if args.runs is not None:
            cfg = cfg.replace("study", runs=args.runs)
        if args.chunk_runs is not None:
            cfg = cfg.replace("study", chunk_runs=args.chunk_runs)
        if args.slots is not None:
            cfg = cfg.replace("study", slots=args.slots)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from rssm_jax import configure_cpu

    configure_cpu()  # XLA reads its flags once, when jax is imported
    import jax

    jax.config.update("jax_enable_x64", True)
    # XLA's persistent cache lets a rerun of a config skip the chunk's compile;
    # RSSM_JAX_CACHE="" turns it off.
    cache = os.environ.get("RSSM_JAX_CACHE", os.path.expanduser("~/.cache/rssm_jax/xla"))
    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    devices = None
    if args.device is not None:
        try:
            devices = jax.devices(args.device)
        except RuntimeError as e:
            print(f"error: --device {args.device}: {e}", file=sys.stderr)
            return 2
    from rssm_jax.study import run_robustness, run_study

    try:  # combinations of keys that each pass alone (v_h below the human's speed, ...)
        cfg.sim()
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2

    t0 = time.perf_counter()

    def say(line):
        print(f"[{time.perf_counter() - t0:7.1f} s] {line}", flush=True)

    try:
        if args.cmd == "robustness":
            if not 1 <= args.robots <= 100000:
                raise ConfigError(f"--robots: {args.robots} is outside [1, 100000]")
            prov = run_robustness(cfg, args.out, args.robots, devices=devices, progress=say)
        else:
            prov = run_study(cfg, args.out, devices=devices, progress=say)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    say(f"done: {prov['study']} on {prov['device']}, wall {prov['wall_s']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
