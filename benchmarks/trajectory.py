"""Compile time and wall time of whole spreading trajectories at the default Config.

Cases: a 200 s protrusive-zipper trajectory and a 200 s discrete-adhesion trajectory
(ρ_l = 1000 µm⁻², site_shift = 0), each with the model's viscosity and the default parameters,
saved every second (201 save times, interpolated between steps).

compile_s is the time of `jax.jit(make_simulator(model, Config())).lower(...).compile()`;
run_s is the median wall time of the compiled call (`jax.block_until_ready`) over `--repeats`
calls (default 3); steps is the number of time steps the run took. Targets: ≤ 10 s each for
compile and run, printed beside the measurements.

Usage::

    python benchmarks/trajectory.py [--repeats 3] [--json PATH] [--quick]

`--quick` (smoke test): 5 s trajectories on 8 + 4 elements, one repeat.
"""

import argparse
import json
import os
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

T_END, N_SAVE = 200.0, 201
CASES = (("protrusive", {}), ("discrete", {"rho_l": 1000.0}))
TARGET_S = 10.0


def measure(name, changes, repeats, config=None, t_end=T_END, n_save=N_SAVE):
    import jaxspread

    model = jaxspread.get_model(name)
    params = jaxspread.validate(jaxspread.Params(mu=model.viscosity).replace(**changes))
    config = config or jaxspread.Config()
    t_save = jnp.asarray(np.linspace(0.0, t_end, n_save))
    fn = jax.jit(jaxspread.make_simulator(model, config))
    t0 = time.perf_counter()
    compiled = fn.lower(params, t_save).compile()
    compile_s = time.perf_counter() - t0
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = jax.block_until_ready(compiled(params, t_save))
        walls.append(time.perf_counter() - t0)
    return {
        "case": f"{name} {t_end:g} s" + "".join(f", {k} = {v:g}" for k, v in changes.items()),
        "model": name,
        "compile_s": round(compile_s, 2),
        "run_s": round(statistics.median(walls), 2),
        "run_s_all": [round(w, 2) for w in walls],
        "steps": int(traj.steps),
        "ms_per_step": round(1e3 * statistics.median(walls) / int(traj.steps), 2),
        "status": traj.message(),
        "final_contact_area_um2": round(float(traj.contact_area[-1]), 2),
        "config": {"n_free": config.n_free, "n_disk": config.n_disk,
                   "max_steps": config.max_steps},
    }


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, help="timed calls (median); 3, quick 1")
    parser.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    parser.add_argument("--quick", action="store_true", help="smoke run: 5 s on 8 + 4 elements")
    args = parser.parse_args(argv)
    from stokes_step import machine

    import jaxspread

    repeats = args.repeats or (1 if args.quick else 3)
    if args.quick:
        config, t_end, n_save = jaxspread.Config(n_free=8, n_disk=4), 5.0, 6
    else:
        config, t_end, n_save = jaxspread.Config(), T_END, N_SAVE

    info = machine()
    print(f"# {info['processor']}, {info['nproc']} CPUs, jax {info['jax']} ({info['backend']}), "
          f"load {info['loadavg_1_5_15']}", flush=True)
    rows = []
    for name, changes in CASES:
        print(f"measuring {name} ({t_end:g} s, compile + {repeats} runs)…", flush=True)
        rows.append(measure(name, changes, repeats, config, t_end, n_save))
    head = ("case", "compile (s)", "target", "run (s)", "target", "steps", "ms/step", "status")
    print()
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for r in rows:
        ok_c = "≤ 10 ✓" if r["compile_s"] <= TARGET_S else "≤ 10 ✗"
        ok_r = "≤ 10 ✓" if r["run_s"] <= TARGET_S else "≤ 10 ✗"
        print(f"| {r['case']} | {r['compile_s']:.1f} | {ok_c} | {r['run_s']:.1f} | {ok_r} | "
              f"{r['steps']} | {r['ms_per_step']:.1f} | {r['status']} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": info, "target_s": TARGET_S, "results": rows}, fh, indent=2,
                      ensure_ascii=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
