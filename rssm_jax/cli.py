"""``python -m rssm_jax run CONFIG [--out DIR] [--runs N] [--device cpu|gpu]``."""

from __future__ import annotations

import argparse
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rssm_jax", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run", help="run (or resume) a study config")
    run.add_argument("config", help="a TOML study config, e.g. configs/table1.toml")
    run.add_argument("--out", default=None, help="results folder (default results/<name>)")
    run.add_argument("--runs", type=int, default=None, help="override study.runs")
    run.add_argument("--device", choices=("cpu", "gpu"), default=None)
    args = ap.parse_args(argv)

    # Validate before jax starts: a bad config fails in a second and writes nothing.
    from rssm_jax.config import ConfigError, load_config

    try:
        cfg = load_config(args.config)
        if args.runs is not None:
            cfg = cfg.replace("study", runs=args.runs)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    # isort: off
    import rssm_jax  # noqa: F401  (the CPU XLA flag before jax)
    import jax

    # isort: on

    jax.config.update("jax_enable_x64", True)
    devices = None
    if args.device is not None:
        try:
            devices = jax.devices(args.device)
        except RuntimeError as e:
            print(f"error: --device {args.device}: {e}", file=sys.stderr)
            return 2
    from rssm_jax.study import run_study

    t0 = time.perf_counter()

    def say(line):
        print(f"[{time.perf_counter() - t0:7.1f} s] {line}", flush=True)

    try:
        prov = run_study(cfg, args.out, devices=devices, progress=say)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    say(f"done: {prov['study']} on {prov['device']}, wall {prov['wall_s']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
