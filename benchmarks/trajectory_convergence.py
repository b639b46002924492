"""Spatial and temporal convergence of a spreading trajectory (DESIGN.md §4 item 6).

Runs the protrusive zipper to 120 s at N free-surface elements and again at 2N with all time-step
limits halved, and prints the largest relative change of the contact area over 10–120 s
(target < 1 %). Usage: `python benchmarks/trajectory_convergence.py [--n 32] [--model protrusive]`.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    from jaxspread import Config, Params, get_model, make_simulator

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=32, help="coarse free-surface elements")
    parser.add_argument("--model", default="protrusive")
    parser.add_argument("--t-end", type=float, default=120.0)
    args = parser.parse_args(argv)
    model = get_model(args.model)
    t = jnp.arange(0.0, args.t_end + 1e-9, 10.0)
    areas = []
    for n, factor in ((args.n, 1.0), (2 * args.n, 0.5)):
        config = Config(n_free=n, n_disk=n // 2, courant=0.1 * factor, stability=1.5 * factor,
                        dt_max=factor, max_steps=12000)
        start = time.perf_counter()
        traj = jax.jit(make_simulator(model, config))(Params(mu=model.viscosity), t)
        areas.append(np.asarray(traj.contact_area))
        print(f"N = {n:3d}, time-step limits × {factor}: {traj.message()}, {int(traj.steps)} steps, "
              f"{time.perf_counter() - start:.0f} s; A_c(t_end) = {areas[-1][-1]:.2f} µm²")
    change = np.max(np.abs(areas[1][1:] / areas[0][1:] - 1))
    print(f"largest relative change of the contact area over 10–{args.t_end:g} s: {change:.2e} (target < 1e-2)")


if __name__ == "__main__":
    main()
