"""The command line the study benchmarks share: CONFIG [--runs N] [--json F]."""

from __future__ import annotations

import argparse


def parse(doc: str, argv=None, extra=()):
    """(arguments, the StudyConfig of CONFIG with ``--runs`` applied); ``extra`` holds
    (flag, argparse keywords) pairs of a script's own options."""
    from rssm_jax.config import load_config

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--runs", type=int, default=None)
    ap.add_argument("--json", default=None)
    for flag, kw in extra:
        ap.add_argument(flag, **kw)
    args = ap.parse_args(argv)
    cfg = load_config(args.config)
    if args.runs is not None:
        cfg = cfg.replace("study", runs=args.runs)
    return args, cfg
