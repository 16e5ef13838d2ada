"""A stream's checks three ways: the library's chunk against two programs per check.

    python benchmarks/check_loop.py [--lanes 8] [--checks 40] [--reps 3]

``lanes`` lanes of the Table 1 batch (configs/table1.toml) on one device, from rest,
``checks`` supervisor checks each way, after a warm-up call:

- fused: ``simulate._run_chunk``, one program, a scan over the checks (the library's);
- split, flat: per check the batched check and the batched plant period as two
  programs over flat leaf lists, called from a host loop (``edcc4e1``'s accelerator
  path, no longer in the library: unmeasured on a GPU, and on the CPU 1.2-1.5x the fused
  chunk's time per check);
- split, pytrees: the same two programs taking the pytrees themselves (``f05d20d``),
  whose MJX dataclasses flatten in Python at every call (on an H100, 2.85 ms per check
  more than the fused chunk: ``benchmarks/RESULTS.md`` item 15).

Prints the best of ``reps`` per check. Where the device runs a program inline in the
calling thread (XLA:CPU) or the host's time per check adds to the device's (a GPU
whose loops need the host between iterations), the split rows exceed the fused one by
the host's cost of a check's two dispatches. The metrics of the three are not compared
here (``f05d20d``'s tests/test_simulate.py did: counts equal, floats to 1e-12).
"""

from __future__ import annotations

import argparse
import functools
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import study as st  # noqa: E402
from rssm_jax.config import load_config  # noqa: E402
from rssm_jax.robot import panda  # noqa: E402


def _check_lanes(sup, q, qd, k0, j, inputs, nominal, cfg):
    """Every lane's check k0[l] + j: the new SupervisorState."""
    return jax.vmap(lambda s, a, b, k, i: sim._check(s, a, b, k + j, i, nominal, cfg))(
        sup, q, qd, k0, inputs)


def _period_lanes(data, acc, sup, k0, j, inputs, fields, nominal, pl, cfg):
    """Every lane's plant period after that check: (data, acc)."""
    return jax.vmap(lambda d, a, s, k, i, f: sim._period(d, a, s, k + j, i, f, nominal, pl, cfg))(
        data, acc, sup, k0, inputs, fields)[0]


_check_tree = jax.jit(_check_lanes, static_argnames=("cfg",))
_period_tree = jax.jit(_period_lanes, static_argnames=("cfg",))


@functools.cache
def _flat_programs(state_def, sup_def, const_def, cfg):
    """The two programs over flat lists of leaves (jit flattens a list in C++)."""

    def check(state, sup, k0, j, const):
        data, _ = jax.tree.unflatten(state_def, state)
        inputs, _, nominal, _ = jax.tree.unflatten(const_def, const)
        new = _check_lanes(jax.tree.unflatten(sup_def, sup), data.qpos, data.qvel, k0, j,
                           inputs, nominal, cfg)
        return jax.tree.leaves(new)

    def period(state, sup, k0, j, const):
        data, acc = jax.tree.unflatten(state_def, state)
        return jax.tree.leaves(_period_lanes(data, acc, jax.tree.unflatten(sup_def, sup), k0,
                                             j, *jax.tree.unflatten(const_def, const), cfg))

    return jax.jit(check), jax.jit(period)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, default=8)
    ap.add_argument("--checks", type=int, default=40)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args(argv)
    L, N = args.lanes, args.checks
    cfg = load_config("configs/table1.toml").replace("study", runs=-(-L // 7))
    robot, simcfg = panda(), cfg.sim()
    batched, replicated = sim._shardings(jax.devices()[:1])
    pl, nom = sim._stream_constants(robot, simcfg, replicated)
    inp = jax.device_put(jax.tree.map(lambda x: x[:L], st.study_inputs(cfg, robot)), batched)
    fields, carry = sim._init_lanes(pl, nom, inp, simcfg)
    carry = jax.device_put(carry, batched)
    k0 = jax.device_put(np.zeros(L, np.int32), batched)
    steps = [jax.device_put(np.int32(j), replicated) for j in range(N)]

    def pytrees(carry):
        data, sup, acc = carry
        for j in steps:
            sup = _check_tree(sup, data.qpos, data.qvel, k0, j, inp, nom, simcfg)
            data, acc = _period_tree(data, acc, sup, k0, j, inp, fields, nom, pl, simcfg)
        return data, sup, acc

    const, const_def = jax.tree.flatten((inp, fields, nom, pl))

    def flat(carry):
        data, sup, acc = carry
        state, state_def = jax.tree.flatten((data, acc))
        sup, sup_def = jax.tree.flatten(sup)
        check, period = _flat_programs(state_def, sup_def, const_def, simcfg)
        for j in steps:
            sup = check(state, sup, k0, j, const)
            state = period(state, sup, k0, j, const)
        return state, sup

    ways = {
        "fused": lambda c: sim._run_chunk(c, fields, inp, k0, nom, pl, simcfg, N)[0],
        "split, flat": flat,
        "split, pytrees": pytrees,
    }
    dev = jax.devices()[0]
    print(f"{dev.platform}: {dev.device_kind}, {L} lanes, {N} checks, best of {args.reps}")
    print("| chunk | first call s | ms per check |\n| --- | --- | --- |")
    for name, f in ways.items():
        t = time.perf_counter()
        jax.block_until_ready(f(carry))
        first = time.perf_counter() - t
        best = np.inf
        for _ in range(args.reps):
            t = time.perf_counter()
            jax.block_until_ready(f(carry))
            best = min(best, time.perf_counter() - t)
        print(f"| {name} | {first:.1f} | {1e3 * best / N:.2f} |", flush=True)


if __name__ == "__main__":
    main()
