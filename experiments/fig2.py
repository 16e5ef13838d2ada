"""Fig. 2: nominal motion against the path-consistent stops of 5th and 4th degree.

python experiments/fig2.py [--out results/figures/fig2]
"""

import argparse

import rssm_jax

rssm_jax.configure_cpu()  # before jax is imported
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from rssm_jax.plots import fig2_stop_laws  # noqa: E402
from rssm_jax.robot import Uncertainty, panda, param_box  # noqa: E402
from rssm_jax.trajectory import nominal_timing, random_task  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/figures/fig2")
    ap.add_argument("--t-star", type=float, default=3.0, help="stop start t* (s)")
    ap.add_argument("--stop-time", type=float, default=0.3, help="T (s)")
    args = ap.parse_args()
    robot = panda()
    path = random_task(jax.random.PRNGKey(0), robot, param_box(robot, Uncertainty()))
    t_n = 10.0
    print(fig2_stop_laws(path, nominal_timing(args.t_star, t_n), args.stop_time, t_n, args.out))


if __name__ == "__main__":
    main()
