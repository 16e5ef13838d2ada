"""A CLI run's start before the study's clock, in parts: importing jax, starting the
devices' clients, importing the study's modules; the clients started in line, or in a
thread while the modules import (as ``rssm_jax.cli`` does).

    python benchmarks/startup.py serial|thread

Run each in a fresh process, alternating, after a first run that warms the file cache.
"""

from __future__ import annotations

import sys
import threading
import time


def main(argv=None):
    how = (sys.argv[1:] if argv is None else argv)[0]
    if how not in ("serial", "thread"):
        sys.exit("usage: startup.py serial|thread")
    t0 = time.perf_counter()
    import rssm_jax

    rssm_jax.configure_cpu()  # before jax is imported
    import jax

    jax.config.update("jax_enable_x64", True)
    t1 = time.perf_counter()
    if how == "thread":
        threading.Thread(target=jax.devices, daemon=True).start()
    else:
        jax.devices()
    t2 = time.perf_counter()
    from rssm_jax.study import run_study  # noqa: F401

    t3 = time.perf_counter()
    dev = jax.devices()[0]
    t4 = time.perf_counter()
    print(f"{how}: import jax {t1 - t0:.2f} s, clients {t2 - t1:.2f} s, study modules "
          f"{t3 - t2:.2f} s, devices ready {t4 - t3:.2f} s; total {t4 - t0:.2f} s "
          f"({dev.device_kind})")


if __name__ == "__main__":
    main()
