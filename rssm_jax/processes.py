"""The processes of a job: one per host (or per GPU), joined by JAX's distributed runtime.

A study run by N processes (``rssm-jax run --coordinator HOST:PORT --num-processes N
--process-id I``, or ``--distributed`` under Slurm or Open MPI) splits each chunk's lanes
among them: process p simulates lane l where l % N == p on its own devices
(``jax.local_devices()``), keeps its finished rows in a partial file of its own, and the
rows meet at the chunk's end (:func:`allgather_json`), when process 0 writes the chunk
file; process 0 alone writes ``results/``. The exchange goes through JAX's collectives
(``multihost_utils.process_allgather``; on CPUs over Gloo), so the processes need no
shared file system. With one process every function here is a no-op or the identity.
"""

from __future__ import annotations

import json
import os

import jax
import numpy as np

__all__ = ["initialize", "count", "index", "allgather_json", "broadcast_json", "raise_any",
           "together"]


def initialize(coordinator: str | None, num_processes: int | None, process_id: int | None,
               auto: bool = False) -> None:
    """Joins the job (``jax.distributed.initialize``) before any jax computation: with
    ``auto`` the cluster (Slurm, Open MPI) is detected, else the three arguments are
    given (``coordinator`` "host:port" of process 0). On CPUs the collectives use Gloo."""
    if "JAX_CPU_COLLECTIVES_IMPLEMENTATION" not in os.environ:
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if auto:
        jax.distributed.initialize()
    else:
        jax.distributed.initialize(coordinator_address=coordinator,
                                   num_processes=num_processes, process_id=process_id)
    # Arrays made without a device (MJX's put_model, jit outputs) stay on this process's.
    jax.config.update("jax_default_device", jax.local_devices()[0])


def count() -> int:
    return jax.process_count()


def index() -> int:
    return jax.process_index()


def allgather_json(obj) -> list:
    """``obj`` (JSON-serialisable) of every process, in process order: [obj of 0, ...]."""
    if count() == 1:
        return [obj]
    from jax.experimental import multihost_utils

    data = np.frombuffer(json.dumps(obj).encode(), np.uint8)
    sizes = np.asarray(multihost_utils.process_allgather(np.array([data.size], np.int64)))
    sizes = sizes.reshape(-1)
    # A power of two, so that the gather compiles for few sizes over a study's chunks.
    padded = np.zeros(1 << int(sizes.max()).bit_length(), np.uint8)
    padded[: data.size] = data
    every = np.asarray(multihost_utils.process_allgather(padded))
    return [json.loads(bytes(every[i, : int(sizes[i])]).decode()) for i in range(count())]


def broadcast_json(obj):
    """Process 0's ``obj``, on every process."""
    return allgather_json(obj)[0]


def together(step, error=RuntimeError):
    """``step()``'s result; with several processes an exception of any process's step is
    raised on every process (as ``error``, naming the process and the exception), so that
    no process goes on to a collective alone. With one process the step runs as it is."""
    if count() == 1:
        return step()
    try:
        out, message = step(), None
    except Exception as e:  # noqa: BLE001 - every failure must reach the other processes
        out, message = None, f"{type(e).__name__}: {e}"
    raise_any(message, error)
    return out


def raise_any(message: str | None, error=ValueError) -> None:
    """Raises ``error`` on every process when any process has a ``message`` (the first
    one, named by its process), so that no process goes on to a collective alone."""
    for p, m in enumerate(allgather_json(message)):
        if m:
            raise error(m if count() == 1 else f"process {p}: {m}")
