"""Convergence study of spreading trajectories: which resolution and step size are converged.

For every model version (at the paper's settings) it runs each candidate setting (elements,
grading, time-step strategy, Courant number, Δt_max) and its refined twin (2× elements on the
free surface and the disk, ¼ of the Courant number, of Δt_max and of `Config.contact_advance`,
same grading), and prints the
largest relative difference of the contact area over the save times from 10 s to the end, the
step count and the run time after compile. `Config()` is chosen from this table: the cheapest
setting within 1 % of its refined run for every model.

Usage: `python benchmarks/trajectory_convergence.py [--quick] [--json out.json]
[--models protrusive,discrete] [--sizes 16,24,32] [--courants 0.2,0.4]`
"""

import argparse
import json
import time

import jax
import numpy as np

CASES = {  # model: (parameters besides the model's viscosity, t_end s)
    "protrusive": ({}, 200.0),
    "protrusive-adhesion": ({"rho_l": 1000.0}, 200.0),
    "discrete": ({"rho_l": 1000.0}, 200.0),
    "brownian": ({"rho_l": 1000.0}, 400.0),
    "brownian-1e4": ({"rho_l": 10000.0}, 600.0),  # the paper's 100 % density (Fig 3B)
}


def run(model_name, extra, t_end, config, quick=False):
    """(contact areas at the save times, status message, steps, run seconds after compile)."""
    from jaxspread import Params, get_model, make_simulator

    model = get_model(model_name.split("-1e4")[0])
    params = Params(mu=model.viscosity, **extra)
    t = np.arange(0.0, t_end + 1e-9, 1.0 if quick else 5.0)
    fn = jax.jit(make_simulator(model, config, t_end))
    traj = fn(params, t)  # compile + first run
    jax.block_until_ready(traj.contact_area)
    start = time.perf_counter()
    traj = fn(params, t)
    jax.block_until_ready(traj.contact_area)
    return t, np.asarray(traj.contact_area), traj.message(), int(traj.steps), time.perf_counter() - start


def refined(config):
    import dataclasses

    step = dataclasses.replace(config.step, courant=config.step.courant / 4)
    fine = dataclasses.replace(config, n_free=2 * config.n_free, n_disk=2 * config.n_disk, step=step,
                               dt_max=config.dt_max / 4, contact_advance=config.contact_advance / 4,
                               max_steps=None)
    return fine, dataclasses.replace(fine, max_steps=3 * fine.budget(400.0))


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    from jaxspread import Config, Explicit, SemiImplicit

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: 8 elements, 5 s, two models")
    parser.add_argument("--models", default=",".join(CASES), help=f"comma-separated cases: {', '.join(CASES)}")
    parser.add_argument("--sizes", default="24", help="free-surface elements of the candidates")
    parser.add_argument("--courants", default="0.15", help="Courant numbers of the candidates")
    parser.add_argument("--stretch", type=float, default=0.0, help="node grading (0: Chebyshev)")
    parser.add_argument("--dt-max", type=float, default=1.0, help="largest step of the candidates (s)")
    parser.add_argument("--explicit", action="store_true", help="also the explicit step at 48 + 24, stretch 1.2")
    parser.add_argument("--json", help="write the rows to this file")
    args = parser.parse_args(argv)
    models = args.models.split(",")
    sizes = [int(s) for s in args.sizes.split(",")]
    courants = [float(c) for c in args.courants.split(",")]
    if args.quick:
        models, sizes, courants = ["protrusive", "brownian"], [8], [0.4]
    rows = []
    print(f"{'model':20s} {'setting':34s} {'steps':>6s} {'run_s':>7s} {'max_dev':>8s}  status")
    for name in models:
        extra, t_end = CASES[name]
        if args.quick:
            t_end = 5.0
        candidates = [Config(n_free=n, n_disk=n // 2, stretch=args.stretch, step=SemiImplicit(courant=c),
                             dt_max=args.dt_max) for n in sizes for c in courants]
        if args.explicit:
            candidates.append(Config(n_free=48, n_disk=24, stretch=1.2, step=Explicit()))
        cache = {}
        for config in candidates:
            ref, generous = refined(config)
            if ref not in cache:  # a generous budget: the refined run is not the one measured
                cache[ref] = run(name, extra, t_end, generous, args.quick)
            t, a_ref, msg_ref, steps_ref, _ = cache[ref]
            t, a, msg, steps, seconds = run(name, extra, t_end, config, args.quick)
            late = t >= (1.0 if args.quick else 10.0)
            dev = np.abs(a[late] / a_ref[late] - 1)
            worst = float(np.max(dev))
            setting = (f"{type(config.step).__name__}({config.step.courant:g}) N={config.n_free}"
                       f" s={config.stretch:g} dt={config.dt_max:g}")
            print(f"{name:20s} {setting:34s} {steps:6d} {seconds:7.2f} {worst:8.2%}  {msg} (ref: {msg_ref}, "
                  f"{steps_ref} steps)", flush=True)
            rows.append({"model": name, "n_free": config.n_free, "stretch": config.stretch,
                         "step": type(config.step).__name__, "courant": config.step.courant,
                         "dt_max": config.dt_max, "steps": steps, "run_s": seconds, "max_rel_dev": worst,
                         "at_worst_s": float(t[late][np.argmax(dev)]), "status": msg,
                         "ref_status": msg_ref, "ref_steps": steps_ref})
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
