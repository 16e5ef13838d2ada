"""A CPU's streams all on the first host device, or on a host device each, round after
round.

    python benchmarks/streams.py configs/table1.toml --runs 4 [--rounds 2]

``simulate`` runs one stream of slots per device it is given, each in a thread of its
own, and on a CPU puts them all on the first device, which runs their programs at once
and compiles one chunk for them. The other way gives each stream a device of its own
(each compiling its chunk), by wrapping ``simulate._layout``. Simulates the config's runs
× payload bounds both ways (each way's first call compiles and is not timed), then times
each way in turn, ``--rounds`` times, so that both see the same machine load, and checks
that the metrics agree bit for bit.
"""

from __future__ import annotations

import time

import _study_args

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from rssm_jax import simulate as sim  # noqa: E402
from rssm_jax import study as st  # noqa: E402


def main(argv=None):
    args, cfg = _study_args.parse(__doc__, argv, [("--rounds", dict(type=int, default=2))])
    robot = cfg.robot()
    simcfg = cfg.sim(robot)
    inputs = jax.block_until_ready(st.study_inputs(cfg, robot))
    devices = jax.devices()
    shared = sim._layout

    def each(*a):
        recording, groups, per = shared(*a)
        return recording, groups if recording else [[d] for d in devices[: len(groups)]], per

    ways = {"all on the first": shared, "a device each": each}
    walls = {w: [] for w in ways}
    first = {}
    for r in range(args.rounds + 1):
        for w, layout in ways.items():
            sim._layout = layout
            t0 = time.perf_counter()
            m, _ = sim.simulate(inputs, robot, simcfg)
            if r:
                walls[w].append(time.perf_counter() - t0)
            first.setdefault(w, m)
    a, b = first.values()
    same = all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b),
                                                       strict=True))
    L = len(jax.tree.leaves(inputs)[0])
    print(f"\n{devices[0].device_kind} x{len(devices)}, jax {jax.__version__}, commit "
          f"{st.git_commit()}; {L} lanes through {sim.default_slots(L)} slots; metrics "
          f"{'bit for bit the same' if same else 'DIFFER'}\n")
    print("| streams | wall s, by round | median |\n| --- | --- | --- |")
    for w, s in walls.items():
        print(f"| {w} | {', '.join(f'{x:.1f}' for x in s)} | {np.median(s):.1f} |")


if __name__ == "__main__":
    main()
