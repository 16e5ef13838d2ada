"""A study's batch sharded over 1, 2, 4, ... and all local devices: wall time, scaling
efficiency and per-run parity with one device.

    python benchmarks/scaling.py configs/table1.toml --runs 800       # a multi-GPU host
    XLA_FLAGS=--xla_force_host_platform_device_count=4 \\
        python benchmarks/scaling.py configs/quick.toml --runs 4        # the path, on CPU

Every device count simulates the same inputs (the config's runs × payload bounds as one
batch, placed by ``simulate``'s NamedSharding over the first k devices); efficiency is
wall(1) / (k · wall(k)). Forced host devices share the machine's cores, so CPU timings
say nothing about scaling: only the parity column means something there.
"""

from __future__ import annotations

import json
import os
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
    args, cfg = _study_args.parse(__doc__, argv)
    robot = cfg.robot()
    R, bounds = cfg["study"]["runs"], cfg["study"]["payload_bounds"]
    inputs = st.study_inputs(cfg, robot)
    devices = jax.devices()
    counts = sorted({k for k in (1, 2, 4, 8, 16) if k <= len(devices)} | {len(devices)})
    rows, ref = [], None
    for k in counts:
        t0 = time.perf_counter()
        m, _ = sim.simulate(inputs, robot, cfg.sim(robot), devices=devices[:k])
        wall = time.perf_counter() - t0
        m = {f: np.asarray(v) for f, v in m.__dict__.items()}
        if ref is None:
            ref = m
        floats = [f for f in m if m[f].dtype.kind == "f"]
        diff = max(
            float(np.max(np.abs(np.where(np.isfinite(ref[f]), ref[f] - m[f], 0.0)), initial=0.0))
            for f in floats
        )
        same_int = all(np.array_equal(ref[f], m[f]) for f in m if m[f].dtype.kind in "biu")
        rows.append(dict(devices=k, wall_s=wall, max_abs_diff=diff, integers_identical=same_int))
    w1 = rows[0]["wall_s"]
    dev = devices[0]
    print(f"# Scaling: {args.config}, {R} runs x {len(bounds)} bounds = {R * len(bounds)} "
          f"lanes on {dev.platform}: {dev.device_kind} (XLA_FLAGS="
          f"{os.environ.get('XLA_FLAGS', '')!r}, commit {st.git_commit()})\n")
    print("| devices | wall [s] | efficiency | max |Δ| vs 1 device | integer metrics |")
    print("| --- | --- | --- | --- | --- |")
    for r in rows:
        eff = w1 / (r["devices"] * r["wall_s"])
        print(f"| {r['devices']} | {r['wall_s']:.1f} | {eff:.2f} | {r['max_abs_diff']:.1e} | "
              f"{'identical' if r['integers_identical'] else 'DIFFER'} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
