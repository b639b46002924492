"""Time each stage of one simulation step separately (each stage jit-compiled on its own).

Stages of `timeloop.make_simulator`'s step at a given `Config` (default: the simulator's
default, 24 free-surface and 12 disk elements), on the resting cell of the discrete model (the cost of every stage is
independent of the shape: fixed array shapes, fixed iteration counts):

- `diagnostics`: areas, volume, tension (`timeloop._diagnostics`; the step calls it 3×);
- `traction`: curvatures, normals, the model's stresses (`Model.tractions`);
- `traction Jacobian`: ∂f/∂x of the traction for the semi-implicit step (`stepping`);
- `kernels`: the ring-kernel table alone (targets × Gauss points of both segments, elliptic
  integrals included), as `stokes.operators` evaluates it;
- `assembly`: all of `stokes.operators` (kernel table, log-singular corrections, interpolation
  of the densities to the Gauss points: the single- and double-layer matrices);
- `dense solve`: `jnp.linalg.solve` of the collocation system;
- `solve_mixed`: the whole Stokes solve (assembly + system + solve);
- `semi-implicit velocity`: `SemiImplicit.velocity` (assembly, Jacobian, explicit solve for the
  Courant limit, linearized solve);
- `contact rule`: `model.contact.update` (discrete bonds, or continuum crossing);
- `redistribution`: `geometry.redistribute` along the advected curve;
- `full step`: the simulator's scan with every step active (`max_steps` steps, a t_end far
  beyond reach), time per step, including the scan's bookkeeping and recording.

Each stage is timed as the median of `--repeats` calls after one warm-up call.

Usage::

    python benchmarks/profile_step.py [--model discrete] [--n-free 24] [--n-disk 12] [--repeats 50]
        [--json PATH] [--quick]

`--quick` (smoke test): 8 + 4 elements, 3 repeats, 5 full steps.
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


def _time(fn, args, repeats):
    """(compile_s, median_ms, min_ms) of the jitted `fn(*args)`."""
    t0 = time.perf_counter()
    compiled = jax.jit(fn).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    return compile_s, 1e3 * statistics.median(times), 1e3 * min(times)


def stages(model_name="discrete", n_free=24, n_disk=12, full_steps=200):
    """[(name, fn, args, per)] for every stage; `per` divides the measured time (steps)."""
    import jaxspread
    from jaxspread.numerics import geometry as geo
    from jaxspread.numerics import stepping, stokes
    from jaxspread.simulation import timeloop as tl
    from jaxspread.physics.models import Frozen

    model = jaxspread.get_model(model_name)
    params = jaxspread.Params(mu=model.viscosity, contact_radius0=2.0)
    config = jaxspread.Config(n_free=n_free, n_disk=n_disk)
    boundary = tl._boundary(config.n_free, config.n_disk, config.stretch)
    seg = boundary.segments[0]
    r, z = tl.resting_cell(seg, params)

    def diagnostics(r, z):
        return tl._diagnostics(seg, r, z, params)

    memory = model.contact.init(params, r[-1])

    def tractions(r, z):
        diag = tl._diagnostics(seg, r, z, params)
        amp = model.amplitude(params, diag["ratio"], diag["contact_area"], diag["contact_area"], memory)
        return model.tractions(seg, params, Frozen(diag["tension"], amp, r[-1]))

    def traction(r, z):
        spectral, local = tractions(r, z)
        return stepping._total(spectral, local, r, z)

    def jacobian(r, z):
        spectral, local = tractions(r, z)
        return stepping._traction_jacobian(stokes.mixed_system(boundary, r, z).velocity_index, spectral, local, r, z)

    def semi_implicit(r, z):
        spectral, local = tractions(r, z)
        return stepping.SemiImplicit().velocity(boundary, r, z, spectral, local, params.mu, 1.0, 1.0)

    def kernel_table(r, z):
        rd, zd = boundary.disk_nodes(r[-1])
        r0 = jnp.concatenate([r, rd[:-1]])
        z0 = jnp.concatenate([z, zd[:-1]])
        out = []
        for (rs, zs), s, q in zip([(r, z), (rd, zd)], boundary.segments, boundary.quad):
            fr = geo.frame(s, q.mats, rs, zs)
            kern, _ = stokes._kernels(r0[:, None], z0[:, None], stokes._row(fr))
            out.append(jnp.stack(stokes._flatten(kern)))
        return out

    def assembly(r, z):
        rd, zd = boundary.disk_nodes(r[-1])
        return stokes.operators(boundary, [(r, z), (rd, zd)])

    trac = jax.jit(traction)(r, z)

    def system(r, z):
        n = seg.n
        rd, zd = boundary.disk_nodes(r[-1])
        ops = stokes.operators(boundary, [(r, z), (rd, zd)])
        rows = boundary.rows
        a = jnp.concatenate([ops.double[rows][:, boundary.point_cols(np.arange(n))],
                             -ops.single[1][rows][:, boundary.seg_cols(1)]], axis=1)
        b = ops.single[0][rows] @ jnp.concatenate(trac) / params.mu
        return a, b

    a, b = jax.jit(system)(r, z)

    def solve_mixed(r, z):
        return stokes.solve_mixed(boundary, r, z, trac, params.mu)

    (ur, uz), _ = jax.jit(solve_mixed)(r, z)
    dt = 0.05 * float(jnp.max(jnp.abs(jnp.concatenate([ur, uz])))) ** -1 * 0.01
    r1, z1 = (r + dt * ur).at[0].set(0.0), (z + dt * uz).at[-1].set(0.0)
    diag = jax.jit(diagnostics)(r, z)

    def contact(r1, z1):  # the free surface before the step is the resting cell
        return model.contact.update(seg, (r, z), (r1, z1), memory, params, diag, dt)

    def redistribute(r1, z1):
        return geo.redistribute(seg, r1, z1, end_theta=0.01)

    run = jaxspread.make_simulator(model, jaxspread.Config(n_free=n_free, n_disk=n_disk, max_steps=full_steps))
    t_save = jnp.asarray([0.0, 1e6])

    def full(r, z):  # r, z unused: the simulator builds its own resting cell
        return run(params, t_save).steps

    return [
        ("diagnostics", diagnostics, (r, z), 1),
        ("traction", traction, (r, z), 1),
        ("traction Jacobian", jacobian, (r, z), 1),
        ("kernels", kernel_table, (r, z), 1),
        ("assembly", assembly, (r, z), 1),
        ("dense solve", jnp.linalg.solve, (a, b), 1),
        ("solve_mixed", solve_mixed, (r, z), 1),
        ("semi-implicit velocity", semi_implicit, (r, z), 1),
        ("contact rule", contact, (r1, z1), 1),
        ("redistribution", redistribute, (r1, z1), 1),
        ("full step", full, (r, z), full_steps),
    ], {"unknowns": int(a.shape[0]), "points": boundary.n_points,
        "gauss_points": [int(q.weights.size) for q in boundary.quad]}


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", default="discrete")
    p.add_argument("--n-free", type=int, default=24)
    p.add_argument("--n-disk", type=int, default=12)
    p.add_argument("--repeats", type=int, default=50, help="timed calls per stage (median)")
    p.add_argument("--full-steps", type=int, default=200, help="steps of the full-step scan")
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="smoke run: 8 + 4 elements, 3 repeats, 5 full steps")
    args = p.parse_args(argv)
    if args.quick:
        args.n_free, args.n_disk, args.repeats, args.full_steps = 8, 4, 3, 5
    from stokes_step import machine

    info = machine()
    print(f"# {info['processor']}, {info['nproc']} CPUs, jax {info['jax']} ({info['backend']}), "
          f"load {info['loadavg_1_5_15']}", flush=True)
    todo, sizes = stages(args.model, args.n_free, args.n_disk, args.full_steps)
    print(f"# model {args.model}, n_free = {args.n_free}, n_disk = {args.n_disk}: "
          f"{sizes['points']} collocation points, {sizes['unknowns']} unknowns, Gauss points per "
          f"segment {sizes['gauss_points']}", flush=True)
    rows = []
    print("\n| stage | compile (s; 0: compiled during setup) | median (ms) | min (ms) |\n|---|---:|---:|---:|")
    for name, fn, fargs, per in todo:
        reps = max(3, args.repeats // per) if per > 1 else args.repeats
        c, med, mn = _time(fn, fargs, reps)
        med, mn = med / per, mn / per
        rows.append({"stage": name, "compile_s": round(c, 2), "median_ms": round(med, 3),
                     "min_ms": round(mn, 3)})
        print(f"| {name} | {c:.2f} | {med:.3f} | {mn:.3f} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": info, "args": vars(args), "sizes": sizes, "results": rows}, fh,
                      indent=2, ensure_ascii=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
