"""Command-line interface: the `jaxspread` console script and `python -m jaxspread`.

Subcommands (DESIGN.md §5):
- `demo`: the Stokes-solver demonstration (below). `simulate` and `fit` are added here when the
  simulator and the fitting layer exist; each subcommand is one `_add_<name>` function that
  registers its parser and its handler.

`jaxspread demo [--out DIR] [--n N]` does three real solves in interface units (µm, s, Pa, mN/m),
with the resting-cell values of `Params` (radius d0/2 = 4.25 µm, µ = 1660 Pa·s, s0 = 0.8 µm) and
the resting tension of Eq 1 (τ = 0.01 mN/m):
1. a free viscous drop perturbed by a 1 % Legendre P2 mode, time-integrated (RK4) over three
   relaxation times for ε = ±0.01; the measured decay rate is compared with Lamb's;
2. a resting cell (spherical cap, contact radius 3 µm, on the no-slip disk, uniform tension): an
   exact equilibrium, so the computed velocity is the solver's residual;
3. the same cap pushed outward near the contact line by the protrusion profile of Eq 8,
   σ(s) = 1000 Pa·exp(−(s_c − s)/s0): velocity field, disk traction, force and volume balance.
It prints a table, and writes `relaxation.png`, `velocity_field.png` and `summary.json` to DIR.
"""

import argparse
import json
import math
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
from numpy.polynomial import legendre

from . import geometry as geo
from . import laws, stokes
from .analytic import lamb_rate
from .params import Params

# Tension in the solver's units: traction = τκ is in Pa when κ is in 1/µm, so τ goes in Pa·µm;
# 1 mN/m = 1e-3 N/m = 1e-3 Pa·m = 1e3 Pa·µm.
PA_UM_PER_MN_M = 1e3

DEMO_N_MIN, DEMO_N_MAX = 16, 256
DEMO_CONTACT_RADIUS = 3.0  # µm
DEMO_PROTRUSION = 1000.0  # Pa, at the contact line
DEMO_EPSILON = 0.01  # P2 amplitude of the relaxing drop, relative to its radius
DEMO_RELAXATION_TIMES = 3.0


class DemoError(RuntimeError):
    """A demo step failed (non-finite solve); the message says which step."""


def _log(msg):
    print(msg, file=sys.stderr, flush=True)


def _tension_traction(seg, r, z, tension):
    km, ka = geo.curvatures(seg, r, z)
    nr, nz = geo.node_normals(seg, r, z)
    return -tension * (km + ka) * nr, -tension * (km + ka) * nz


def _check_finite(step, *arrays):
    for a in arrays:
        if not bool(jnp.all(jnp.isfinite(a))):
            raise DemoError(f"{step}: the Stokes solve returned non-finite values")


def _p2_amplitude(r, z):
    """P2 coefficient of a Legendre fit of R(ψ) (P1 absorbs any drift), length units of r, z."""
    r, z = np.asarray(r), np.asarray(z)
    radius = np.hypot(r, z)
    return legendre.legfit(z / radius, radius, 8)[2]


def relax_drop(
    n, radius, tension, mu, epsilon=DEMO_EPSILON, relaxation_times=DEMO_RELAXATION_TIMES
):
    """Time-integrate a P2-perturbed free drop and measure the mode's decay rate.

    **Arguments:** `n` elements pole to pole; `radius` (µm), `tension` (Pa·µm), `mu` (Pa·s).

    **Returns:** a dict with the measured rate (average of ε = ±`epsilon`, which cancels the O(ε)
    nonlinear bias), Lamb's rate, times, amplitudes and the volume drift.
    """
    b = stokes.DropBoundary(n)
    seg = b.segments[0]
    t_visc = mu * radius / tension  # s
    exact = float(lamb_rate(2, tension, mu, radius))
    # RK4 is stable for dt·λ_max ≲ 2.8; the fastest discrete mode relaxes at ≈ (n/2)/t_visc.
    dt_max = t_visc * min(0.1, 3.0 / n)
    t_end = relaxation_times / exact
    steps = math.ceil(t_end / dt_max)
    dt = t_end / steps

    @jax.jit
    def velocity(r, z):
        return stokes.solve_traction(b, r, z, _tension_traction(seg, r, z, tension), mu)

    redistribute = jax.jit(lambda r, z: geo.redistribute(seg, r, z))
    volume = jax.jit(lambda r, z: geo.volume_under(seg, r, z))

    runs = {}
    for sign in (+1, -1):
        eps = sign * epsilon
        r, z = geo.drop_nodes(
            seg.basis, lambda p, e=eps: radius * (1 + e * legendre.legval(np.cos(p), [0, 0, 1]))
        )
        r, z = redistribute(r, z)
        v0 = float(volume(r, z))
        amps, vols = [_p2_amplitude(r, z)], [v0]
        profiles = [(0.0, np.asarray(r), np.asarray(z))]
        snapshots = {round(steps * j / 3) for j in (1, 2, 3)}
        reports = {max(1, round(steps * j / 4)) for j in (1, 2, 3, 4)}
        t0 = time.perf_counter()
        for k in range(steps):
            k1 = velocity(r, z)
            k2 = velocity(r + 0.5 * dt * k1[0], z + 0.5 * dt * k1[1])
            k3 = velocity(r + 0.5 * dt * k2[0], z + 0.5 * dt * k2[1])
            k4 = velocity(r + dt * k3[0], z + dt * k3[1])
            r = r + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            z = z + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            r, z = redistribute(r, z)
            _check_finite("drop relaxation", r, z)
            amps.append(_p2_amplitude(r, z))
            vols.append(float(volume(r, z)))
            if k + 1 in snapshots:
                profiles.append(((k + 1) * dt, np.asarray(r), np.asarray(z)))
            if k + 1 in reports:
                _log(
                    f"      ε = {eps:+.2f}: step {k + 1}/{steps}, t = {(k + 1) * dt:.0f} s, "
                    f"P2 amplitude {amps[-1] / radius:+.2e}·a ({time.perf_counter() - t0:.1f} s)"
                )
        t = dt * np.arange(steps + 1)
        rate = -np.polyfit(t, np.log(np.abs(amps)), 1)[0]
        runs[eps] = {
            "t": t,
            "amplitude": np.asarray(amps),
            "rate": float(rate),
            "volume_drift": float(np.max(np.abs(np.asarray(vols) / v0 - 1))),
            "profiles": profiles,
        }
    rate = 0.5 * sum(run["rate"] for run in runs.values())
    return {
        "n": n,
        "dt": dt,
        "steps": steps,
        "t_end": t_end,
        "t_visc": t_visc,
        "rate": rate,
        "lamb": exact,
        "rel_err": abs(rate / exact - 1),
        "rates": {eps: run["rate"] for eps, run in runs.items()},
        "volume_drift": max(run["volume_drift"] for run in runs.values()),
        "runs": runs,
    }


def cap_solves(n, radius, contact_radius, tension, mu, protrusion, s0):
    """The resting cap and the protrusion-pushed cap on the no-slip disk (one compiled solve).

    **Returns:** a dict of the two solutions (µm/s, Pa) and their diagnostics.
    """
    b = stokes.SubstrateBoundary(n, n // 2)
    seg, disk = b.segments
    r, z = geo.cap_nodes(seg.basis, radius, contact_radius)
    rd, zd = b.disk_nodes(r[-1])
    nr, nz = geo.node_normals(seg, r, z)
    fr_t, fz_t = _tension_traction(seg, r, z, tension)
    s = geo.arc_length(seg, r, z)  # from the top pole, µm
    sigma = protrusion * jnp.exp(-(s[-1] - s) / s0)  # Eq 8, along the outward normal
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
    rest["laplace"] = 2 * tension / radius
    gz = rest["f_disk"][1]
    rest["disk_pressure_err"] = float(np.max(np.abs(gz - rest["laplace"])) / rest["laplace"])
    _log(f"      resting cap solved ({rest['wall_s_with_compile']:.1f} s with compilation)")
    _log(f"[3/3] protrusion-pushed cap: σ = {protrusion:g} Pa·exp(−(s_c − s)/{s0} µm) along n")
    push = diagnostics("pushed cap", fr_t + sigma * nr, fz_t + sigma * nz)
    push["sigma"] = np.asarray(sigma)
    push["s"] = np.asarray(s)
    _log(f"      pushed cap solved ({push['wall_s'] * 1e3:.0f} ms)")
    return {
        "r": np.asarray(r),
        "z": np.asarray(z),
        "rd": np.asarray(rd),
        "nr": np.asarray(nr),
        "nz": np.asarray(nz),
        "rest": rest,
        "push": push,
        "n_disk": n // 2,
    }


def _plot_relaxation(path, relax, radius):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), layout="constrained")
    ax, ax2 = fig.subplots(1, 2)
    for eps, run in relax["runs"].items():
        ax.semilogy(
            run["t"],
            np.abs(run["amplitude"]) / radius,
            "o",
            ms=3,
            label=f"ε = {eps:+.2f}: rate {run['rate']:.4e} 1/s",
        )
    t = relax["runs"][DEMO_EPSILON]["t"]
    ax.semilogy(
        t,
        DEMO_EPSILON * np.exp(-relax["lamb"] * t),
        "k-",
        lw=1,
        label=f"Lamb: {relax['lamb']:.4e} 1/s",
    )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("|P2 amplitude| / a")
    ax.set_title("Free drop: decay of the P2 mode")
    ax.legend(fontsize=8)
    run = relax["runs"][DEMO_EPSILON]
    for t_snap, r, z in run["profiles"]:
        psi = np.arctan2(r, z)
        ax2.plot(
            np.degrees(psi),
            (np.hypot(r, z) - radius) * 1e3,
            ".-",
            ms=3,
            label=f"t = {t_snap:.0f} s",
        )
    ax2.set_xlabel("polar angle ψ (degrees)")
    ax2.set_ylabel("R(ψ) − a (nm)")
    ax2.set_title(f"Drop shape, ε = +{DEMO_EPSILON} (a = {radius} µm)")
    ax2.legend(fontsize=8)
    fig.savefig(path, dpi=120)


def _plot_velocity(path, caps):
    from matplotlib.figure import Figure

    r, z, rd = caps["r"], caps["z"], caps["rd"]
    push = caps["push"]
    ur, uz = push["u"]
    gr, gz = push["f_disk"]
    fig = Figure(figsize=(13, 4.5), layout="constrained")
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
    tension = tension_mN * PA_UM_PER_MN_M  # Pa·µm
    mu = p.mu  # Pa·s
    t_start = time.perf_counter()

    _log(
        f"[1/3] free drop, a = {radius} µm, µ = {mu} Pa·s, τ = {tension_mN} mN/m, {n} elements: "
        f"P2 relaxation over {DEMO_RELAXATION_TIMES:g} relaxation times (RK4, ε = ±{DEMO_EPSILON})"
    )
    relax = relax_drop(n, radius, tension, mu)
    _log(
        f"[2/3] resting cap on the no-slip disk ({n} + {n // 2} elements, contact radius "
        f"{DEMO_CONTACT_RADIUS} µm)"
    )
    caps = cap_solves(n, radius, DEMO_CONTACT_RADIUS, tension, mu, DEMO_PROTRUSION, p.s0)
    _log(f"      writing figures and summary.json to {out}")
    _plot_relaxation(out / "relaxation.png", relax, radius)
    _plot_velocity(out / "velocity_field.png", caps)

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
            "contact_radius_um": DEMO_CONTACT_RADIUS,
            "protrusion_Pa": DEMO_PROTRUSION,
            "s0_um": p.s0,
        },
        "relaxation": {
            "n": n,
            "epsilon": DEMO_EPSILON,
            "dt_s": relax["dt"],
            "steps": relax["steps"],
            "t_end_s": relax["t_end"],
            "viscous_time_s": relax["t_visc"],
            "rate_per_s": relax["rate"],
            "lamb_rate_per_s": relax["lamb"],
            "rate_rel_err": relax["rel_err"],
            "rate_plus_eps_per_s": relax["rates"][DEMO_EPSILON],
            "rate_minus_eps_per_s": relax["rates"][-DEMO_EPSILON],
            "volume_drift_rel": relax["volume_drift"],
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
    with open(out / "summary.json", "w") as fh:
        json.dump(summary, fh, indent=2, ensure_ascii=False)
    return summary


def _print_demo_table(summary, out):
    rl, rc, pc = summary["relaxation"], summary["resting_cell"], summary["pushed_cell"]
    rows = [
        (
            "free drop: P2 decay rate (±ε average)",
            f"{rl['rate_per_s']:.5e} 1/s",
            f"Lamb {rl['lamb_rate_per_s']:.5e} 1/s, rel. error {rl['rate_rel_err']:.1e}",
        ),
        (
            "free drop: volume drift",
            f"{rl['volume_drift_rel']:.1e}",
            f"{rl['steps']} RK4 steps of {rl['dt_s']:.1f} s",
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


def _demo_n(text):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not DEMO_N_MIN <= n <= DEMO_N_MAX:
        raise argparse.ArgumentTypeError(
            f"must be between {DEMO_N_MIN} and {DEMO_N_MAX} elements, got {n} (the demo's range: "
            f"the contact line needs several elements, and the dense solves cost ∝ n³)"
        )
    return n


def _cmd_demo(args, parser):
    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        parser.error(f"--out {out}: cannot create the directory ({e.strerror})")
    try:
        summary = run_demo(out, args.n)
    except DemoError as e:
        print(f"jaxspread demo: error: {e}", file=sys.stderr)
        return 1
    _print_demo_table(summary, out)
    return 0


def _add_demo(subparsers):
    p = subparsers.add_parser(
        "demo",
        help="Stokes-solver demonstration: drop relaxation, resting cell, protrusion-pushed cell",
        description="Relax a P2-perturbed drop and compare with Lamb's rate; solve a resting cell "
        "and a cell pushed by a protrusion stress at the contact line; write PNGs and summary.json.",
    )
    p.add_argument(
        "--out",
        default="jaxspread_demo_out",
        metavar="DIR",
        help="output directory (created if needed; default: %(default)s)",
    )
    p.add_argument(
        "--n",
        type=_demo_n,
        default=64,
        metavar="N",
        help=f"free-surface elements, {DEMO_N_MIN}–{DEMO_N_MAX} "
        "(the disk gets N/2; default: %(default)s)",
    )
    p.set_defaults(handler=lambda args: _cmd_demo(args, p))


def build_parser():
    parser = argparse.ArgumentParser(
        prog="jaxspread",
        description="Differentiable axisymmetric Stokes simulator of immune-cell spreading "
        "(units: µm, s, Pa, mN/m).",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_demo(subparsers)
    return parser


def main(argv=None):
    """Entry point of the `jaxspread` console script; returns the exit status."""
    jax.config.update("jax_enable_x64", True)
    args = build_parser().parse_args(argv)
    return args.handler(args)
