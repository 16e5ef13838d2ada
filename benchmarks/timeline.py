"""The CLI with every line it prints, and every log line, stamped with the seconds since
this script started (and the thread that wrote it): where a run's start-up goes.

    JAX_LOG_COMPILES=1 RSSM_JAX_CACHE= python benchmarks/timeline.py \
        run configs/table1.toml --out DIR

Takes ``rssm-jax``'s arguments and runs :func:`rssm_jax.cli.entry` with them, so the
run is ``make table1``'s but for the stamps; ``JAX_LOG_COMPILES=1`` adds jax's
"Finished tracing / lowering / XLA compilation" lines, each then stamped with when it
ended.
"""

from __future__ import annotations

import builtins
import logging
import sys
import threading
import time

T0 = time.perf_counter()


def _stamp() -> str:
    return f"{time.perf_counter() - T0:8.3f} [{threading.current_thread().name}]"


class _Stamped(logging.Formatter):
    def format(self, record):
        return f"{_stamp()} {record.getMessage()}"


def main(argv=None):
    handler = logging.StreamHandler()
    handler.setFormatter(_Stamped())
    logging.getLogger().addHandler(handler)
    plain = builtins.print

    def stamped(*args, **kwargs):
        if kwargs.get("file") in (None, sys.stdout):
            plain(f"{time.perf_counter() - T0:8.3f}", *args, **kwargs)
        else:
            plain(*args, **kwargs)

    builtins.print = stamped
    from rssm_jax.cli import entry

    entry(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    main()
