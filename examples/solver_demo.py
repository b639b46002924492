"""The Stokes solver's demonstration: three real solves against exact solutions.

Run as `python examples/solver_demo.py --out DIR [--n N]`. In interface units (µm, s, Pa, mN/m),
with the resting-cell values of `jaxspread.Params` (radius d0/2 = 4.25 µm, µ = 1660 Pa·s,
s0 = 0.8 µm) and the resting tension of Eq 1 (τ = 0.01 mN/m):
1. a free viscous drop perturbed by a 1 % Legendre P2 mode, time-integrated (RK4) over three
   relaxation times for ε = ±0.01 (`jaxspread.simulation.drop.relaxation_rate`); the measured decay rate is
   compared with Lamb's;
2. a resting cell (spherical cap, contact radius 3 µm, on the no-slip disk, uniform tension): an
   exact equilibrium, so the computed velocity is the solver's residual;
3. the same cap pushed outward near the contact line by the protrusion stress of Eq 8
   (`jaxspread.physics.stresses.protrusion_stress`, 1000 Pa at the contact line): velocity field, disk
   traction, force and volume balance.
It prints a table and writes `relaxation.png`, `velocity_field.png` and `summary.json` to DIR.
Exit status 2 for bad options, 1 if a solve returned non-finite values, 130 on Ctrl-C.
"""

import argparse
import math
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Params
from jaxspread.simulation import drop
from jaxspread.physics import laws, stresses
from jaxspread.app import plotting
from jaxspread.numerics import stokes
from jaxspread.numerics import geometry as geo
from jaxspread.physics.analytic import lamb_rate
from jaxspread.app.output import OutputError, prepare_out_dir, write_json

N_MIN, N_MAX = 16, 256
CONTACT_RADIUS = 3.0  # µm
PROTRUSION = 1000.0  # Pa, at the contact line
EPSILON = 0.01  # P2 amplitude of the relaxing drop, relative to its radius
RELAXATION_TIMES = 3.0


class DemoError(RuntimeError):
    """A solve returned non-finite values; the message says which."""


def _log(msg):
    print(msg, file=sys.stderr, flush=True)


def _check_finite(step, *arrays):
    for a in arrays:
        if not bool(jnp.all(jnp.isfinite(a))):
            raise DemoError(f"{step}: the Stokes solve returned non-finite values")


def relax_drop(n, radius, tension, mu):
    """The P2 decay rate of a free drop, measured by `drop.relaxation_rate` for ε = ±`EPSILON`.

    The drop is scale-free: it is integrated with radius, tension and viscosity 1 and its rate
    scaled by τ/(µa). **Arguments:** `n` elements pole to pole; `radius` (µm), `tension`
    (Pa·µm), `mu` (Pa·s). **Returns:** a dict of the mean rate (the ±ε average cancels the O(ε)
    nonlinear bias), the rate per sign, Lamb's rate and the time grid.
    """
    t_visc = mu * radius / tension  # s
    exact = float(lamb_rate(2, tension, mu, radius))
    # RK4 is stable for dt·λ_max ≲ 2.8; the fastest discrete mode relaxes at ≈ (n/2)/t_visc.
    t_end = RELAXATION_TIMES / exact
    steps = math.ceil(t_end / (t_visc * min(0.1, 3.0 / n)))
    dt = t_end / steps
    rates = {}
    for eps in (EPSILON, -EPSILON):
        t0 = time.perf_counter()
        rates[eps] = drop.relaxation_rate(2, eps, n, dt / t_visc, steps) / t_visc
        _log(f"      ε = {eps:+.2f}: {steps} steps, rate {rates[eps]:.5e} 1/s "
             f"({time.perf_counter() - t0:.1f} s)")
    rate = 0.5 * sum(rates.values())
    return {"n": n, "dt": dt, "steps": steps, "t_end": t_end, "t_visc": t_visc, "rate": rate,
            "lamb": exact, "rel_err": abs(rate / exact - 1), "rates": rates}


def cap_solves(n, radius, contact_radius, tension_mN, mu, protrusion, s0):
    """The resting cap and the protrusion-pushed cap on the no-slip disk (one compiled solve).

    **Returns:** a dict of the two solutions (µm/s, Pa) and their diagnostics.
    """
    b = stokes.SubstrateBoundary(n, n // 2)
    seg, disk = b.segments
    r, z = geo.cap_nodes(seg.basis, radius, contact_radius)
    rd, zd = b.disk_nodes(r[-1])
    nr, nz = geo.node_normals(seg, r, z)
    fr_t, fz_t = stresses.cortex_stress(tension_mN, *geo.curvatures(seg, r, z), nr, nz)
    s = geo.arc_length(seg, r, z)  # from the top pole, µm
    pr, pz = stresses.protrusion_stress(protrusion, s, s[-1], s0, nr, nz)
    solve = jax.jit(lambda fr, fz: stokes.solve_mixed(b, r, z, (fr, fz), mu))
    area = float(geo.surface_area(seg, r, z) + geo.surface_area(disk, rd, zd))

    def diagnostics(name, fr, fz):
        t0 = time.perf_counter()
        (ur, uz), (gr, gz) = jax.block_until_ready(solve(fr, fz))
        wall = time.perf_counter() - t0
        _check_finite(name, ur, uz, gr, gz)
        speed = np.hypot(np.asarray(ur), np.asarray(uz))
        force_free = float(geo.surface_integral(seg, r, z, fz))
        force_disk = float(geo.surface_integral(disk, rd, zd, gz))
        flux = float(geo.surface_integral(seg, r, z, ur * nr + uz * nz))
        return {
            "u": (np.asarray(ur), np.asarray(uz)),
            "f_disk": (np.asarray(gr), np.asarray(gz)),
            "max_speed": float(speed.max()),
            "argmax_speed": int(speed.argmax()),
            "force_free_z": force_free,
            "force_disk_z": force_disk,
            "force_imbalance": abs(force_free + force_disk) / max(abs(force_free), abs(force_disk)),
            "volume_rate": flux,
            "volume_rate_rel": abs(flux) / max(speed.max() * area, 1e-300),
            "wall_s": wall,
        }

    t0 = time.perf_counter()
    rest = diagnostics("resting cap", fr_t, fz_t)
    rest["wall_s_with_compile"] = time.perf_counter() - t0
    rest["laplace"] = 2 * tension_mN * stresses.MN_PER_M_PER_UM_IN_PA / radius
    gz = rest["f_disk"][1]
    rest["disk_pressure_err"] = float(np.max(np.abs(gz - rest["laplace"])) / rest["laplace"])
    _log(f"      resting cap solved ({rest['wall_s_with_compile']:.1f} s with compilation)")
    _log(f"[3/3] protrusion-pushed cap: σ = {protrusion:g} Pa·exp(−(s_c − s)/{s0} µm) along n")
    push = diagnostics("pushed cap", fr_t + pr, fz_t + pz)
    push["sigma"] = np.asarray(pr * nr + pz * nz)
    push["s"] = np.asarray(s)
    _log(f"      pushed cap solved ({push['wall_s'] * 1e3:.0f} ms)")
    return {"r": np.asarray(r), "z": np.asarray(z), "rd": np.asarray(rd), "rest": rest,
            "push": push, "n_disk": n // 2}


def plot_relaxation(path, relax):
    """|P2 amplitude|/a against time: Lamb's decay and the measured rates (log scale)."""
    t = np.linspace(0.0, relax["t_end"], relax["steps"] + 1)
    fig = plotting.figure((6, 4))
    ax = fig.subplots()
    ax.semilogy(t, EPSILON * np.exp(-relax["lamb"] * t), "k-", lw=1,
                label=f"Lamb: {relax['lamb']:.4e} 1/s")
    for k, (eps, rate) in enumerate(relax["rates"].items()):
        ax.semilogy(t[k::2], EPSILON * np.exp(-rate * t[k::2]), "o", ms=3,
                    label=f"measured, ε = {eps:+.2f}: {rate:.4e} 1/s")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|P2 amplitude| / a")
    ax.set_title(f"Free drop: decay of the P2 mode (rel. error {relax['rel_err']:.1e})")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def plot_velocity(path, caps):
    """Velocity of the pushed cell, the traction on the disk and the applied stress."""
    r, z, rd = caps["r"], caps["z"], caps["rd"]
    push = caps["push"]
    ur, uz = push["u"]
    gr, gz = push["f_disk"]
    fig = plotting.figure((13, 4.5))
    ax, ax2, ax3 = fig.subplots(1, 3, width_ratios=[1.6, 1, 1])
    scale = push["max_speed"] / 0.9  # (µm/s) per µm of arrow: the fastest node gets a 0.9 µm arrow
    for sgn in (1, -1):
        ax.plot(sgn * r, z, "-", color="0.3", lw=1)
        quiver = ax.quiver(
            sgn * r,
            z,
            sgn * ur,
            uz,
            push["sigma"],
            cmap="viridis",
            angles="xy",
            scale_units="xy",
            scale=scale,
        )
    ax.quiverkey(quiver, 0.4, 0.3, push["max_speed"], f"{push['max_speed']:.2g} µm/s", labelpos="E")
    fig.colorbar(
        quiver, ax=ax, label="protrusion stress at the node (Pa)", location="bottom", shrink=0.6
    )
    ax.plot([-rd[-1], rd[-1]], [0, 0], "-", color="C3", lw=3, label="no-slip contact disk")
    ax.axhline(0, color="0.7", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("r (µm)")
    ax.set_ylabel("z (µm)")
    ax.set_title("Velocity of the pushed cell (no slip on the disk)")
    ax.legend(fontsize=8, loc="upper right")
    ax2.plot(rd, gz, "o-", ms=3, label="f_z (normal)")
    ax2.plot(rd, gr, "s-", ms=3, label="f_r (shear)")
    ax2.set_xlabel("r (µm)")
    ax2.set_ylabel("disk traction σ·n (Pa)")
    ax2.set_title("Traction on the disk (singular at the contact line)")
    ax2.legend(fontsize=8)
    ax3.plot(push["s"], push["sigma"], "o-", ms=3)
    ax3.set_xlabel("arc length from the top pole s (µm)")
    ax3.set_ylabel("protrusion stress (Pa)")
    ax3.set_title("Applied normal stress (Eq 8)")
    fig.savefig(path, dpi=120)


def run_demo(out, n):
    """Run the demo solves, write the figures and `summary.json` into `out`; return the summary."""
    p = Params()
    radius = p.d0 / 2  # µm
    tension_mN = float(laws.tension(1.0))  # mN/m, Eq 1 at rest
    tension = tension_mN * stresses.MN_PER_M_PER_UM_IN_PA  # Pa·µm
    mu = p.mu  # Pa·s
    t_start = time.perf_counter()
    _log(f"[1/3] free drop, a = {radius} µm, µ = {mu} Pa·s, τ = {tension_mN} mN/m, {n} elements: "
         f"P2 relaxation over {RELAXATION_TIMES:g} relaxation times (RK4, ε = ±{EPSILON})")
    relax = relax_drop(n, radius, tension, mu)
    _log(f"[2/3] resting cap on the no-slip disk ({n} + {n // 2} elements, contact radius "
         f"{CONTACT_RADIUS} µm)")
    caps = cap_solves(n, radius, CONTACT_RADIUS, tension_mN, mu, PROTRUSION, p.s0)
    _log(f"      writing figures and summary.json to {out}")
    plot_relaxation(out / "relaxation.png", relax)
    plot_velocity(out / "velocity_field.png", caps)

    rest, push = caps["rest"], caps["push"]
    summary = {
        "units": {
            "length": "µm",
            "time": "s",
            "stress": "Pa",
            "velocity": "µm/s",
            "tension": "mN/m",
            "viscosity": "Pa·s",
            "force": "pN (Pa·µm² = 1e-12 N = 1 pN)",
        },
        "parameters": {
            "radius_um": radius,
            "tension_mN_per_m": tension_mN,
            "mu_Pa_s": mu,
            "n_free": n,
            "n_disk": caps["n_disk"],
            "contact_radius_um": CONTACT_RADIUS,
            "protrusion_Pa": PROTRUSION,
            "s0_um": p.s0,
        },
        "relaxation": {
            "n": n,
            "epsilon": EPSILON,
            "dt_s": relax["dt"],
            "steps": relax["steps"],
            "t_end_s": relax["t_end"],
            "viscous_time_s": relax["t_visc"],
            "rate_per_s": relax["rate"],
            "lamb_rate_per_s": relax["lamb"],
            "rate_rel_err": relax["rel_err"],
            "rate_plus_eps_per_s": relax["rates"][EPSILON],
            "rate_minus_eps_per_s": relax["rates"][-EPSILON],
        },
        "resting_cell": {
            "max_speed_um_per_s": rest["max_speed"],
            "max_speed_over_tau_over_mu": rest["max_speed"] / (tension / mu),
            "laplace_pressure_Pa": rest["laplace"],
            "disk_pressure_rel_err": rest["disk_pressure_err"],
            "force_imbalance_rel": rest["force_imbalance"],
            "solve_s_with_compile": rest["wall_s_with_compile"],
        },
        "pushed_cell": {
            "max_speed_um_per_s": push["max_speed"],
            "max_speed_node": push["argmax_speed"],
            "max_speed_arc_length_um": float(push["s"][push["argmax_speed"]]),
            "contact_line_arc_length_um": float(push["s"][-1]),
            "force_free_surface_z_pN": push["force_free_z"],
            "force_disk_z_pN": push["force_disk_z"],
            "force_imbalance_rel": push["force_imbalance"],
            "volume_rate_um3_per_s": push["volume_rate"],
            "volume_rate_rel": push["volume_rate_rel"],
            "solve_ms": push["wall_s"] * 1e3,
            "disk_r_um": caps["rd"].tolist(),
            "disk_traction_r_Pa": push["f_disk"][0].tolist(),
            "disk_traction_z_Pa": push["f_disk"][1].tolist(),
        },
        "files": ["relaxation.png", "velocity_field.png", "summary.json"],
        "wall_s": time.perf_counter() - t_start,
    }
    write_json(out / "summary.json", summary)
    return summary


def print_table(summary, out):
    """The summary as a table of quantity, value and the exact reference it is checked against."""
    rl, rc, pc = summary["relaxation"], summary["resting_cell"], summary["pushed_cell"]
    rows = [
        (
            "free drop: P2 decay rate (±ε average)",
            f"{rl['rate_per_s']:.5e} 1/s",
            f"Lamb {rl['lamb_rate_per_s']:.5e} 1/s, rel. error {rl['rate_rel_err']:.1e}",
        ),
        (
            "free drop: time integration",
            f"{rl['steps']} RK4 steps",
            f"of {rl['dt_s']:.1f} s each, over {rl['t_end_s']:.0f} s",
        ),
        (
            "resting cell: max |u|",
            f"{rc['max_speed_um_per_s']:.2e} µm/s",
            f"exact 0; {rc['max_speed_over_tau_over_mu']:.1e} τ/µ",
        ),
        (
            "resting cell: disk pressure",
            f"{summary['resting_cell']['laplace_pressure_Pa']:.5f} Pa (2τ/a)",
            f"max rel. error {rc['disk_pressure_rel_err']:.1e}",
        ),
        (
            "pushed cell: max |u|",
            f"{pc['max_speed_um_per_s']:.4f} µm/s",
            (
                f"at s = {pc['max_speed_arc_length_um']:.2f} µm "
                f"(contact line at {pc['contact_line_arc_length_um']:.2f} µm)"
            ),
        ),
        (
            "pushed cell: axial force on disk",
            f"{pc['force_disk_z_pN']:.2f} pN",
            (
                f"free surface {pc['force_free_surface_z_pN']:.2f} pN; "
                f"imbalance {pc['force_imbalance_rel']:.1e}"
            ),
        ),
        (
            "pushed cell: volume rate ∫u·n dS",
            f"{pc['volume_rate_um3_per_s']:.2e} µm³/s",
            f"{pc['volume_rate_rel']:.1e} of max|u|·area",
        ),
    ]
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"{'quantity':<{w0}}  {'value':<{w1}}  reference / check")
    print(f"{'-' * w0}  {'-' * w1}  {'-' * 17}")
    for a, b, c in rows:
        print(f"{a:<{w0}}  {b:<{w1}}  {c}")
    print(
        f"\nwrote {out / 'relaxation.png'}, {out / 'velocity_field.png'}, {out / 'summary.json'} "
        f"({summary['wall_s']:.0f} s)"
    )


def _elements(text):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not N_MIN <= n <= N_MAX:
        raise argparse.ArgumentTypeError(
            f"must be between {N_MIN} and {N_MAX} elements, got {n} (the contact line needs "
            f"several elements, and the dense solves cost ∝ n³)")
    return n


def main(argv=None):
    """Parse the options, run the demo, print the table; returns the exit status."""
    parser = argparse.ArgumentParser(prog="solver_demo.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="jaxspread_solver_demo_out", metavar="DIR",
                        help="output directory (created if needed; default: %(default)s)")
    parser.add_argument("--n", type=_elements, default=64, metavar="N",
                        help=f"free-surface elements, {N_MIN}–{N_MAX} (the disk gets N/2; "
                        "default: %(default)s)")
    args = parser.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    try:
        out, _ = prepare_out_dir(args.out)
        summary = run_demo(out, args.n)
    except OutputError as e:
        parser.error(str(e))
    except DemoError as e:
        print(f"solver_demo.py: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("solver_demo.py: interrupted", file=sys.stderr)
        return 130
    print_table(summary, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
