"""Compile time and time per solve of the jitted boundary-integral Stokes solves.

Cases (docs/numerics.md §6, "cost is kernel evaluation, not the solve"):
- `mixed`: `solve_mixed` on the resting spherical cap (radius 4.25, contact radius 3.0, contact
  angle above 90°) with N free-surface elements and N/2 disk elements, traction −τ(κ_m + κ_a)n;
- `drop`: `solve_traction` on a free drop (sphere of radius 4.25 with a 1 % P2 perturbation)
  with N elements pole to pole, the same tension traction.

compile_s is the time of `jit(...).lower(...).compile()`; solve_ms is the median wall time of
the compiled call (with `jax.block_until_ready`) over `--repeats` calls after one warm-up call.
The time targets are those of the simulator step (docs/performance.md §1): they
apply to the mixed solve, which is what every time step of a spreading simulation calls.

Usage::

    python benchmarks/stokes_step.py [--sizes 64 128 256] [--repeats 20] [--json PATH] [--quick]

`--quick` (smoke test): N = 8, 2 repeats.
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

TARGETS_MS = {("mixed", 64): 5.0, ("mixed", 128): 15.0}
RADIUS, CONTACT_RADIUS, TENSION, MU = 4.25, 3.0, 1.0, 1.0


def machine():
    """A short description of the machine and software the timings come from."""
    proc = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            names = [line.split(":", 1)[1].strip() for line in fh if line.startswith("model name")]
        if names:
            proc = names[0]
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {
        "processor": proc,
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "loadavg_1_5_15": [round(x, 2) for x in load],
    }


def mixed_case(n):
    from jaxspread.numerics import geometry as geo
    from jaxspread.numerics import stokes

    b = stokes.SubstrateBoundary(n, n // 2)
    seg = b.segments[0]
    r, z = geo.cap_nodes(seg.basis, RADIUS, CONTACT_RADIUS)
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    fr, fz = -TENSION * (km + ka) * nr, -TENSION * (km + ka) * nz
    unknowns = len(b.point_cols(np.arange(n))) + len(b.seg_cols(1))

    def solve(r, z, fr, fz):
        return stokes.solve_mixed(b, r, z, (fr, fz), MU)

    return solve, (r, z, fr, fz), unknowns


def drop_case(n):
    from numpy.polynomial import legendre

    from jaxspread.numerics import geometry as geo
    from jaxspread.numerics import stokes

    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(
        seg.basis, lambda p: RADIUS * (1 + 0.01 * legendre.legval(np.cos(p), [0, 0, 1]))
    )
    r, z = geo.redistribute(seg, r, z)
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    fr, fz = -TENSION * (km + ka) * nr, -TENSION * (km + ka) * nz
    unknowns = len(b.point_cols(np.arange(b.n_points))) + 1  # bordered by ∫u_z dS = 0

    def solve(r, z, fr, fz):
        return stokes.solve_traction(b, r, z, (fr, fz), MU)

    return solve, (r, z, fr, fz), unknowns


def time_case(solve, args, repeats):
    t0 = time.perf_counter()
    compiled = jax.jit(solve).lower(*args).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(*args))  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        times.append(time.perf_counter() - t0)
    out = compiled(*args)
    finite = all(bool(jnp.all(jnp.isfinite(x))) for x in jax.tree_util.tree_leaves(out))
    return compile_s, 1e3 * statistics.median(times), 1e3 * min(times), finite


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--sizes", type=int, nargs="+", help="free-surface element counts N; 64 128 256, quick 8"
    )
    p.add_argument(
        "--repeats",
        type=int,
        help="timed calls per case (median reported), >= 20 recommended; 20, quick 2",
    )
    p.add_argument("--cases", nargs="+", choices=["mixed", "drop"], default=["mixed", "drop"])
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="smoke run at N = 8, 2 repeats")
    args = p.parse_args(argv)
    args.sizes = args.sizes or ([8] if args.quick else [64, 128, 256])
    args.repeats = args.repeats or (2 if args.quick else 20)
    if any(n < 8 for n in args.sizes):
        p.error("--sizes: every N must be >= 8 (the disk gets N/2 >= 4 elements)")
    if args.repeats < 1:
        p.error("--repeats must be >= 1")

    info = machine()
    print(
        f"machine: {info['processor']}, nproc={info['nproc']}, backend={info['backend']}, "
        f"load average {info['loadavg_1_5_15']}"
    )
    print(f"python {info['python']}, jax {info['jax']}, float64, median of {args.repeats} calls")
    print()
    header = (
        f"| {'case':<6} | {'N':>4} | {'unknowns':>8} | {'compile_s':>9} | {'solve_ms':>9} "
        f"| {'min_ms':>8} | {'target':<17} |"
    )
    print(header)
    print("|" + "|".join("-" * (len(c)) for c in header.split("|")[1:-1]) + "|")
    rows = []
    builders = {"mixed": mixed_case, "drop": drop_case}
    for case in args.cases:
        for n in args.sizes:
            solve, fargs, unknowns = builders[case](n)
            compile_s, med_ms, min_ms, finite = time_case(solve, fargs, args.repeats)
            target = TARGETS_MS.get((case, n))
            verdict = (
                ""
                if target is None
                else f"≤ {target:g} ms ({'met' if med_ms <= target else 'not met'})"
            )
            if not finite:
                verdict = (verdict + " NON-FINITE").strip()
            print(
                f"| {case:<6} | {n:>4} | {unknowns:>8} | {compile_s:>9.2f} | {med_ms:>9.2f} "
                f"| {min_ms:>8.2f} | {verdict:<17} |",
                flush=True,
            )
            rows.append(
                {
                    "case": case,
                    "N": n,
                    "n_disk": n // 2 if case == "mixed" else None,
                    "unknowns": unknowns,
                    "compile_s": compile_s,
                    "solve_ms": med_ms,
                    "solve_min_ms": min_ms,
                    "target_ms": target,
                    "finite": finite,
                }
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": info, "repeats": args.repeats, "results": rows}, fh, indent=2)
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
