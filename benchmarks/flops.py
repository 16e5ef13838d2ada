"""Floating-point operations of one rnea, one ia_rnea and one stop-time solve, counted
from the jaxpr (the arithmetic floor of the timings).

    python benchmarks/flops.py

Every arithmetic primitive counts one flop per output element (dot_general 2·M·N·K;
comparisons, selects and nextafter count too: they occupy the same vector lanes);
scan bodies count ``length`` times, while loops once per iteration of their (static)
trip count where one is known, cond the costlier branch. Gathers, reshapes, broadcasts
and conversions count zero: they move bytes, not flops.
"""

from __future__ import annotations

import math

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from jax.extend import core as jcore  # noqa: E402

from rssm_jax import interval as iv  # noqa: E402
from rssm_jax import stoptime as st  # noqa: E402
from rssm_jax.dynamics import ia_rnea, rnea  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box  # noqa: E402
from rssm_jax.trajectory import TaskConfig, TimingState, random_task  # noqa: E402

ARITH = {
    "add", "sub", "mul", "div", "neg", "abs", "max", "min", "sign", "nextafter", "sqrt",
    "rsqrt", "exp", "log", "sin", "cos", "tan", "atan2", "pow", "integer_pow", "square",
    "floor", "ceil", "round", "select_n", "eq", "ne", "lt", "le", "gt", "ge", "and", "or",
    "not", "clamp", "is_finite", "reduce_max", "reduce_min", "reduce_sum", "argmax",
    "argmin", "cumsum", "cummax", "add_any", "expm1", "log1p", "erf", "tanh", "logistic",
    "rem", "reduce_and", "reduce_or", "reduce_prod", "copysign",
}


def _size(v) -> int:
    return math.prod(getattr(v.aval, "shape", ())) if hasattr(v, "aval") else 1


def count(jaxpr) -> int:
    total = 0
    for e in jaxpr.eqns:
        p = e.primitive.name
        sub = [v for v in e.params.values() if isinstance(v, jcore.ClosedJaxpr | jcore.Jaxpr)]
        if p == "scan":
            total += e.params["length"] * count(e.params["jaxpr"].jaxpr)
        elif p == "while":
            body = count(e.params["body_jaxpr"].jaxpr) + count(e.params["cond_jaxpr"].jaxpr)
            total += body * _trip(e)
        elif p == "cond":
            total += max(count(b.jaxpr) for b in e.params["branches"])
        elif p == "dot_general":
            (lc, _), _ = e.params["dimension_numbers"]
            k = math.prod(e.invars[0].aval.shape[d] for d in lc)
            total += 2 * k * _size(e.outvars[0])
        elif sub:
            total += sum(count(s.jaxpr if isinstance(s, jcore.ClosedJaxpr) else s) for s in sub)
        elif p in ARITH:
            n = max(_size(v) for v in e.outvars)
            if p.startswith("reduce_") or p in ("argmax", "argmin"):
                n = _size(e.invars[0])
            total += n
    return total


def _trip(e) -> int:
    # fori_loop(0, n) with static bounds: the carry's (i, upper) literals give n.
    consts = [v.val for v in e.invars if isinstance(v, jcore.Literal)]
    is_int = lambda c: jnp.ndim(c) == 0 and jnp.issubdtype(jnp.asarray(c).dtype, jnp.integer)
    ints = [int(c) for c in consts if is_int(c)]
    return max(ints) if ints else 1


def flops(f, *args) -> int:
    return count(jax.make_jaxpr(f)(*args).jaxpr)


def main():
    robot = panda()
    box = param_box(robot, Uncertainty(payload_mass=(0.0, 1.0)))
    q = jnp.full(7, 0.1)
    rows = [("rnea", flops(lambda q: rnea(robot, q, q, q), q))]
    for m in ("naive", "barycentric", "regressor"):
        rows.append((f"ia_rnea[{m}]", flops(lambda q, m=m: ia_rnea(box, q, q, q, method=m), q)))
        with iv.outward_rounding(False):
            rows.append((f"ia_rnea[{m}], rounding off",
                         flops(lambda q, m=m: ia_rnea(box, q, q, q, method=m), q)))
    path = random_task(jax.random.PRNGKey(0), robot, box, TaskConfig())
    s = TimingState(jnp.float64(0.3), jnp.float64(0.1), jnp.float64(0.0))
    cfg = st.StopTimeConfig(vectorize=True)
    rows.append(("stop_time (grid 32, K 16, Newton 4)", flops(
        lambda s: st.transition_time(box, path, st.stop_transition(s), jnp.float64(0.5), cfg),
        s)))
    print("| function | flops per call |\n| --- | --- |")
    for name, n in rows:
        print(f"| {name} | {n:,} |")


if __name__ == "__main__":
    main()
