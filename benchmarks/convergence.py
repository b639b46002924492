"""Convergence of the boundary-integral Stokes solver against exact solutions (docs/numerics.md §4).

Error against N (elements on the meridian of the free surface; the contact disk gets N/2):
- (a) rigid sphere translating in unbounded fluid (`solve_velocity(exterior=True)`): relative
  error of the drag against 6πµaU, and max error of the traction against −3µU/(2a) ẑ (relative
  to 3µU/(2a));
- (b) sphere with uniform tension (`solve_traction`): max |u| / (τ/µ) (exact: 0);
- (c) spherical cap of radius 4.25 resting on the no-slip disk, contact radius 3.0, contact angle
  above 90° (`lower`) and below (`upper`), uniform tension (`solve_mixed`): max |u| / (τ/µ);
- (d) exact flow of an axial point force outside the cell, in the mixed mode on those caps (traction
  given on the free surface, the exact velocity on the disk): max relative error of u and of the
  disk traction, the worst of the four configurations of tests/test_stokes.py (lower and upper cap,
  force at z = −1.5 and z = 9.0);
- (e) free drop relaxing from a P2 or P3 perturbation (Lamb): time-integrated as in
  tests/test_relaxation.py (RK4, redistribution every step, amplitude by a Legendre fit of R(ψ),
  rate by a log-linear fit over 0 ≤ t ≤ 0.8 µa/τ, average of ε = ±0.01): relative error of the rate
  against 20/19 and 35/22. For N > 128 the step is reduced as 0.05·128/N (explicit stability).

Prints a markdown table (as in docs/validation.md §1) and optionally writes JSON.

Usage::

    python benchmarks/convergence.py [--sizes 32 64 128 256] [--relaxation-sizes 32 64 128]
                                     [--json PATH] [--quick]

`--quick` (smoke test): N = 8 only, the relaxation of P2 only.
"""

import argparse
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread.simulation import drop
from jaxspread.numerics import stokes
from jaxspread.numerics import geometry as geo
from jaxspread.physics.analytic import lamb_rate, point_force_flow
from jaxspread.physics.analytic import sphere_drag as drag_exact


def _max_abs(*arrays):
    return max(float(np.max(np.abs(np.asarray(a)))) for a in arrays)


def _rel(got, exact):
    got = np.concatenate([np.asarray(g) for g in got])
    exact = np.concatenate([np.asarray(e) for e in exact])
    return float(np.max(np.abs(got - exact)) / np.max(np.abs(exact)))


def sphere_drag(n, a=1.3, mu=2.0, speed=0.7):
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: a + 0 * p)
    P = b.n_points
    fr, fz = stokes.solve_velocity(b, r, z, (jnp.zeros(P), speed * jnp.ones(P)), mu, exterior=True)
    scale = 1.5 * mu * speed / a
    drag = -float(geo.surface_integral(seg, r, z, fz))
    return {
        "drag_rel_err": abs(drag / drag_exact(mu, a, speed) - 1),
        "traction_max_err": _max_abs(fr, np.asarray(fz) + scale) / scale,
    }


def sphere_at_rest(n, a=2.0, tau=0.03, mu=5.0):
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    r, z = geo.drop_nodes(seg.basis, lambda p: a + 0 * p)
    u = stokes.solve_traction(b, r, z, drop.tension_traction(seg, r, z, tau), mu)
    return {"sphere_u": _max_abs(*u) / (tau / mu)}


def cap_at_rest(n, upper, a=4.25, contact_radius=3.0, tau=0.02, mu=3.0):
    b = stokes.SubstrateBoundary(n, n // 2)
    seg = b.segments[0]
    r, z = geo.cap_nodes(seg.basis, a, contact_radius, upper=upper)
    u, _ = stokes.solve_mixed(b, r, z, drop.tension_traction(seg, r, z, tau), mu)
    return _max_abs(*u) / (tau / mu)


def exact_flow_mixed(n):
    b = stokes.SubstrateBoundary(n, n // 2)
    seg = b.segments[0]
    err_u, err_f = 0.0, 0.0
    for upper in (False, True):
        r, z = geo.cap_nodes(seg.basis, 4.25, 3.0, upper=upper)
        nr, nz = geo.node_normals(seg, r, z)
        rd, _ = b.disk_nodes(r[-1])
        rd = np.asarray(rd)
        for z_force in (-1.5, 9.0):
            u_ex, f_ex = point_force_flow(
                np.asarray(r), np.asarray(z), np.asarray(nr), np.asarray(nz), z_force
            )
            ud, fd = point_force_flow(
                rd, np.zeros_like(rd), np.zeros_like(rd), -np.ones_like(rd), z_force
            )
            u, f_disk = stokes.solve_mixed(b, r, z, f_ex, 1.0, disk_velocity=ud)
            err_u = max(err_u, _rel(u, u_ex))
            err_f = max(err_f, _rel(f_disk, fd))
    return {"mixed_u_rel_err": err_u, "mixed_f_disk_rel_err": err_f}


def relaxation_rate(n_mode, eps, n_nodes, t_end=0.8):
    """Measured decay rate of P_n on a drop of radius 1, τ = µ = 1 (as tests/test_relaxation.py)."""
    dt = 0.05 * min(1.0, 128 / n_nodes)  # keep RK4 stable on the finest spacing
    return drop.relaxation_rate(n_mode, eps, n_nodes, dt, round(t_end / dt))


def lamb_errors(n, modes=(2, 3)):
    """Rates of P_n, n in `modes` (average of ε = ±0.01), and their relative errors against Lamb's."""
    row = {}
    for mode in modes:
        rate = 0.5 * (relaxation_rate(mode, 0.01, n) + relaxation_rate(mode, -0.01, n))
        row[f"lamb_p{mode}_rate"] = float(rate)
        row[f"lamb_p{mode}_rel_err"] = float(abs(rate / lamb_rate(mode) - 1))
    return row


QUANTITIES = [
    ("drag_rel_err", "(a) exterior sphere: drag rel. error vs 6πµaU"),
    ("traction_max_err", "(a) exterior sphere: max traction error / (3µU/2a)"),
    ("sphere_u", "(b) sphere, uniform tension: max‖u‖ µ/τ"),
    ("cap_lower_u", "(c) cap at rest, θ > 90°: max‖u‖ µ/τ"),
    ("cap_upper_u", "(c) cap at rest, θ < 90° (upper): max‖u‖ µ/τ"),
    ("mixed_u_rel_err", "(d) point-force flow, mixed: u rel. error"),
    ("mixed_f_disk_rel_err", "(d) point-force flow, mixed: disk traction rel. error"),
    ("lamb_p2_rel_err", "(e) Lamb relaxation P2: rate rel. error vs 20/19"),
    ("lamb_p3_rel_err", "(e) Lamb relaxation P3: rate rel. error vs 35/22"),
]


def run(n, relaxation, modes=(2, 3)):
    row = {"N": n}
    row.update(sphere_drag(n))
    row.update(sphere_at_rest(n))
    row["cap_lower_u"] = cap_at_rest(n, upper=False)
    row["cap_upper_u"] = cap_at_rest(n, upper=True)
    row.update(exact_flow_mixed(n))
    if relaxation:
        row.update(lamb_errors(n, modes))
    return row


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--sizes", type=int, nargs="+", help="element counts N; 32 64 128 256, quick 8"
    )
    p.add_argument(
        "--relaxation-sizes",
        type=int,
        nargs="*",
        help="the N (among --sizes or not) at which the Lamb relaxation is run (slow); "
        "32 64 128, quick 8",
    )
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="smoke run at N = 8, relaxation of P2 only")
    args = p.parse_args(argv)
    if args.sizes is None:
        args.sizes = [8] if args.quick else [32, 64, 128, 256]
    if args.relaxation_sizes is None:
        args.relaxation_sizes = [8] if args.quick else [32, 64, 128]
    if any(n < 8 for n in args.sizes + args.relaxation_sizes):
        p.error("every N must be >= 8 (the disk gets N/2 >= 4 elements)")

    sizes = sorted(set(args.sizes) | set(args.relaxation_sizes))
    modes = (2,) if args.quick else (2, 3)
    rows = []
    for n in sizes:
        t0 = time.perf_counter()
        if n in args.sizes:
            row = run(n, relaxation=n in args.relaxation_sizes, modes=modes)
        else:
            row = {"N": n, **lamb_errors(n, modes)}
        row["wall_s"] = time.perf_counter() - t0
        rows.append(row)
        print(f"N = {n}: done in {row['wall_s']:.0f} s", file=sys.stderr, flush=True)

    print("| quantity | " + " | ".join(f"N = {row['N']}" for row in rows) + " |")
    print("|---|" + "---:|" * len(rows))
    for key, title in QUANTITIES:
        cells = [f"{row[key]:.1e}" if key in row else "—" for row in rows]
        print(f"| {title} | " + " | ".join(cells) + " |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"jax": jax.__version__, "results": rows}, fh, indent=2)
        print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
