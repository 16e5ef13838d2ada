"""The MJX plant step against a bare ``mjx.step`` of the same model.

    python benchmarks/plant.py [--lanes 8,700] [--steps 200] [--reps 7]

Times ``lanes`` vmapped runs of the closed loop's plant (computed-torque control on the
nominal model + one MJX step under each run's true robot, as ``rssm_jax.plant``) in a
``lax.scan`` of ``steps`` steps, holding the first waypoint of the benchmark tasks, beside
what it is built from:

- bare ``mjx.step``: the same MJX model shared by every lane, zero command;
- ``mjx.step`` with each run's true model fields (masses, inertias) but no controller;
- the plant as built (per-run fields, computed-torque RNEA, smoothed friction);
- the plant with MJX's passive forces and the Euler step's implicit damping on (both zero
  here: no springs, damping zeroed);
- the plant with MuJoCo's constraint solver on, i.e. the rows of the seven joint limits
  (never active here), cold-started each step (the plant carries no warm start).

Prints the compile time and the median (and min) per step over ``reps`` calls, the kinds
interleaved, and the largest |Δq| between the plant as built and each of the last two.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import mjx  # noqa: E402

from rssm_jax import plant as plant_mod  # noqa: E402
from rssm_jax import simulate as sim  # noqa: E402


def _scan(pl, robot, cfg, steps, kind):
    def run(fields, true, q0):
        if kind == "plant":
            d = plant_mod.init_state(pl, q0)
        else:
            d = pl.blank.replace(qpos=q0)

        def body(d, _):
            if kind == "bare":
                return mjx.step(pl.model, d), None
            if kind == "fields":
                return mjx.step(pl.model.replace(**fields), d), None
            tau, _ = plant_mod.control(robot, cfg, d.qpos, d.qvel, q0, 0 * q0, 0 * q0)
            return plant_mod.step(pl, fields, true, cfg, d, tau), None

        return jax.lax.scan(body, d, None, length=steps)[0].qpos

    return jax.jit(jax.vmap(run))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", default="8")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args(argv)
    dev = jax.devices()[0]
    print(f"device: {dev.platform} {dev.device_kind}; jax {jax.__version__}; "
          f"mujoco {mujoco.__version__}")
    cfg = plant_mod.PlantConfig()
    for lanes in (int(x) for x in args.lanes.split(",")):
        robot, inputs = sim.example_inputs(lanes)
        built = plant_mod.make_plant(robot, cfg)

        def without(bits, built=built):
            m = built.model
            m = m.replace(opt=m.opt.replace(disableflags=m.opt.disableflags & ~bits))
            # A blank data of this model: its constraint rows are sized by its flags.
            return dataclasses.replace(built, model=m, blank=mjx.make_data(m))

        compiled, q_end, times = {}, {}, {}
        kinds = (
            ("bare mjx.step, one shared model", built, "bare"),
            ("mjx.step, per-run model fields", built, "fields"),
            ("as built", built, "plant"),
            ("passive forces and Euler damping on", without(plant_mod.NO_PASSIVE), "plant"),
            ("constraint solver on", without(plant_mod.NO_CONSTRAINT), "plant"),
        )
        for name, pl, kind in kinds:
            fields = jax.vmap(lambda t, pl=pl: plant_mod.run_fields(pl, t))(inputs.true)
            a = (fields, inputs.true, inputs.path.waypoints[:, 0])
            t = time.perf_counter()
            f = _scan(pl, robot, cfg, args.steps, kind).lower(*a).compile()
            compiled[name] = (f, a)
            times[name] = [time.perf_counter() - t]
            q_end[name] = np.asarray(compiled[name][0](*a))
        for _ in range(args.reps):
            for name, (f, a) in compiled.items():
                t = time.perf_counter()
                jax.block_until_ready(f(*a))
                times[name].append(time.perf_counter() - t)
        dq = [np.max(np.abs(q_end["as built"] - q_end[k]))
              for k in ("passive forces and Euler damping on", "constraint solver on")]
        print(f"\n{lanes} lanes, {args.steps} steps, median (min) of {args.reps} calls; "
              f"max |dq| from the plant as built: {dq[0]:.1e} rad with passive forces and "
              f"Euler damping on, {dq[1]:.1e} rad with the constraint solver on")
        print("| plant | compile s | us per step | us per step, min |")
        print("| --- | --- | --- | --- |")
        for name, ts in times.items():
            per = np.asarray(ts[1:]) / args.steps * 1e6
            print(f"| {name} | {ts[0]:.2f} | {np.median(per):.1f} | {per.min():.1f} |")


if __name__ == "__main__":
    main()
