"""Command-line interface: the `jaxspread` console script and `python -m jaxspread`.

Subcommands (DESIGN.md §5); each is one `_add_<name>` function that registers its parser and
its handler:
- `demo`, `fit`: the main job on the bundled example data, and model fits (`fitting.cli`).
- `solver-demo`: the Stokes-solver demonstration (below).
- `simulate`: one model version with chosen parameters (`--set name=value`, `--density RHO`,
  µ = the model's viscosity unless set), to `--t-end` seconds; for the discrete models
  `--shifts K` averages K lateral shifts of the ligand rings (site_shift = k/K) in one `vmap`.
  Writes `trajectory.csv` (time_s, contact_area_um2, cell_area_um2, tension_mN_per_m,
  protrusion_Pa, contact_radius_um, volume_um3, plus bound_sites for the discrete models and
  contact_area_um2_shift<k> with shifts), `shapes.npz` (t, r, z; pole first), `summary.json`,
  `area.png`, `tension_protrusion.png`, `shapes.png` and `spreading.gif`. Exit status 2 for bad
  options (one line naming the problem), 1 if the run stopped early (what it reached is written).

`jaxspread solver-demo [--out DIR] [--n N]` does three real solves in interface units (µm, s, Pa, mN/m),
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
import dataclasses
import json
import math
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from . import geometry as geo
from . import drop, laws, stokes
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


def _check_finite(step, *arrays):
    for a in arrays:
        if not bool(jnp.all(jnp.isfinite(a))):
            raise DemoError(f"{step}: the Stokes solve returned non-finite values")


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

    step = drop.relaxation_stepper(b, tension, mu, dt)
    volume = jax.jit(lambda r, z: geo.volume_under(seg, r, z))

    runs = {}
    for sign in (+1, -1):
        eps = sign * epsilon
        r, z = drop.perturbed_drop(b, radius, 2, eps)
        v0 = float(volume(r, z))
        amps, vols = [drop.mode_amplitude(r, z, 2)], [v0]
        profiles = [(0.0, np.asarray(r), np.asarray(z))]
        snapshots = {round(steps * j / 3) for j in (1, 2, 3)}
        reports = {max(1, round(steps * j / 4)) for j in (1, 2, 3, 4)}
        t0 = time.perf_counter()
        for k in range(steps):
            r, z = step(r, z)
            _check_finite("drop relaxation", r, z)
            amps.append(drop.mode_amplitude(r, z, 2))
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
    fr_t, fz_t = drop.tension_traction(seg, r, z, tension)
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
        print(f"jaxspread solver-demo: error: {e}", file=sys.stderr)
        return 1
    _print_demo_table(summary, out)
    return 0


def _add_solver_demo(subparsers):
    p = subparsers.add_parser(
        "solver-demo",
        help="Stokes-solver demonstration: drop relaxation, resting cell, protrusion-pushed cell",
        description="Relax a P2-perturbed drop and compare with Lamb's rate; solve a resting cell "
        "and a cell pushed by a protrusion stress at the contact line; write PNGs and summary.json.",
    )
    p.add_argument(
        "--out",
        default="jaxspread_solver_demo_out",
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


# ---------------------------------------------------------------------------------------------
# `jaxspread simulate`
# ---------------------------------------------------------------------------------------------

SIM_MODELS = ("brownian", "protrusive", "protrusive-adhesion", "discrete", "discrete-receptor")
SIM_GIF_FRAMES = 80  # at most this many frames in spreading.gif
SIM_PROGRESS_LINES = 10  # about this many progress lines per run
class SimulateError(ValueError):
    """A bad combination of `simulate` options (reported as one line, exit status 2)."""


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _int_at_least(lower):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < lower:
            raise argparse.ArgumentTypeError(f"must be an integer ≥ {lower}, got {value}")
        return value

    return parse


def simulation_params(model, assignments=(), density=None):
    """Parameters of one run: `Params()` with µ = the model's viscosity, then `--set`, `--density`.

    Raises `ValueError` (one line naming the parameter) for unknown names or bad values.
    """
    from .params import params_from_strings

    assignments = list(assignments)
    if density is not None:
        if any(str(a).partition("=")[0].strip() == "rho_l" for a in assignments):
            raise SimulateError(
                "give the ligand density once: --density or --set rho_l=..., not both"
            )
        assignments.append(f"rho_l={density!r}")
    return params_from_strings(Params(mu=model.viscosity), assignments)


def default_n_save(t_end):
    """Save every second between 20 and 200 s (21 to 201 saves); every save is a step boundary."""
    return int(min(201, max(21, round(t_end) + 1)))


def run_batch(params, model, t_save, config, batch_fields=(), retries=0, log=print):
    """Run `make_simulator(model, config)` on `params`, vmapped over `batch_fields` (axis 0).

    The fields named in `batch_fields` must hold 1-D arrays of one common length; the other
    fields are shared (in_axes None), so the whole batch is one compile. A vmapped run pays for
    every step of the scan (the no-op `lax.cond` of finished members becomes a select), so give
    it a tight budget (`config.max_steps`, or None: sized from the last save time by
    `Config.budget`); with `retries` > 0 a run that exhausts its step budget is rerun with twice
    the budget (a new compile each time).

    **Returns:** (trajectory as a pytree of numpy arrays, compile seconds, run seconds, config).
    """
    import equinox as eqx

    from .timeloop import make_simulator

    t_save = jnp.asarray(t_save, dtype=float)
    t_end = float(t_save[-1])
    compile_s = run_s = 0.0
    while True:
        run = make_simulator(model, config, t_end)
        if batch_fields:
            axes = jax.tree_util.tree_map(lambda _: None, params)
            axes = eqx.tree_at(
                lambda p: tuple(getattr(p, f) for f in batch_fields),
                axes,
                (0,) * len(batch_fields),
                is_leaf=lambda x: x is None,
            )
            fn = jax.jit(jax.vmap(run, in_axes=(axes, None)))
        else:
            fn = jax.jit(run)
        t0 = time.perf_counter()
        compiled = fn.lower(params, t_save).compile()
        t1 = time.perf_counter()
        traj = jax.block_until_ready(compiled(params, t_save))
        t2 = time.perf_counter()
        compile_s, run_s = compile_s + t1 - t0, run_s + t2 - t1
        traj = jax.tree_util.tree_map(np.asarray, traj)
        if retries <= 0 or int(np.max(traj.status)) != 3:
            return traj, compile_s, run_s, config
        retries -= 1
        config = dataclasses.replace(config, max_steps=2 * config.budget(t_end))
        log(f"  step budget exhausted; rerunning with max_steps = {config.max_steps}")


def reached_mask(traj, t_save):
    """Which save times a (possibly batched) trajectory reached (unreached entries hold t = 0)."""
    t = np.asarray(traj.t)
    return np.abs(t - t_save) <= 1e-9 * (1.0 + np.abs(t_save))


def _csv_columns(traj, t_save, model, shifts):
    """Columns (name, values) of trajectory.csv; means over shifts when batched."""
    reached = reached_mask(traj, t_save)

    def col(values):
        values = np.where(reached, np.asarray(values, dtype=float), np.nan)
        return values.mean(axis=0) if values.ndim == 2 else values

    columns = [
        ("time_s", np.asarray(t_save, dtype=float)),
        ("contact_area_um2", col(traj.contact_area)),
        ("cell_area_um2", col(traj.cell_area)),
        ("tension_mN_per_m", col(traj.tension)),
        ("protrusion_Pa", col(traj.protrusion)),
        ("contact_radius_um", col(traj.contact_radius)),
        ("volume_um3", col(traj.volume)),
    ]
    if model.name.startswith("discrete"):
        columns.append(("bound_sites", col(traj.bound_sites)))
    if shifts is not None and len(shifts) > 1:
        area = np.where(reached, traj.contact_area, np.nan)
        for k in range(len(shifts)):
            columns.append((f"contact_area_um2_shift{k}", area[k]))
    keep = reached if reached.ndim == 1 else reached.any(axis=0)
    n_rows = int(np.max(np.nonzero(keep)[0])) + 1 if keep.any() else 0
    return [(name, values[:n_rows]) for name, values in columns]


def write_csv(path, columns):
    names = [name for name, _ in columns]
    n = len(columns[0][1]) if columns else 0
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for i in range(n):
            fh.write(",".join(f"{values[i]:.10g}" for _, values in columns) + "\n")


def _outline(r, z):
    """The whole cell's outline from one meridian (pole first): mirror r → −r."""
    r, z = np.asarray(r), np.asarray(z)
    return np.concatenate([-r[::-1], r[1:]]), np.concatenate([z[::-1], z[1:]])


def _shape_limits(r, z):
    half = 1.08 * float(np.nanmax(r))
    top = 1.08 * float(np.nanmax(z))
    return (-half, half), (-0.04 * top, top)


def _plot_area(path, cols, title):
    from matplotlib.figure import Figure

    data = dict(cols)
    t = data["time_s"]
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.subplots()
    shift_cols = [name for name in data if name.startswith("contact_area_um2_shift")]
    for k, name in enumerate(shift_cols):
        ax.plot(t, data[name], lw=0.8, color="0.6", label="single shifts" if k == 0 else None)
    ax.plot(t, data["contact_area_um2"], "C0-", lw=2,
            label=f"mean of {len(shift_cols)} shifts" if shift_cols else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("contact area (µm²)")
    ax.set_title(title, fontsize=10)
    ax.set_xlim(0, t[-1] if len(t) else 1)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    if shift_cols:
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def _plot_tension_protrusion(path, cols, title):
    from matplotlib.figure import Figure

    data = dict(cols)
    t = data["time_s"]
    fig = Figure(figsize=(6, 5.5), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, data["tension_mN_per_m"], "C1-", lw=1.5)
    ax1.set_ylabel("cortical tension (mN/m)")
    ax1.set_title(title, fontsize=10)
    ax1.grid(alpha=0.3)
    ax2.plot(t, data["protrusion_Pa"], "C2-", lw=1.5)
    ax2.set_ylabel("protrusion stress at the\ncontact line (Pa)")
    ax2.set_xlabel("time (s)")
    ax2.grid(alpha=0.3)
    ax2.set_xlim(0, t[-1] if len(t) else 1)
    fig.savefig(path, dpi=110)


def _snapshot_indices(n, count=5):
    return sorted({int(round(i)) for i in np.linspace(0, n - 1, count)})


def _plot_shapes(path, t, r, z, title):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 3.6), layout="constrained")
    ax = fig.subplots()
    xlim, ylim = _shape_limits(r, z)
    for j, i in enumerate(_snapshot_indices(len(t))):
        x, y = _outline(r[i], z[i])
        ax.plot(x, y, "-", lw=1.5, color=f"C{j}", label=f"t = {t[i]:.4g} s")
    ax.axhline(0.0, color="k", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("r (µm)")
    ax.set_ylabel("z (µm)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.savefig(path, dpi=110)


def _write_gif(path, t, r, z, area, title):
    """spreading.gif with matplotlib.animation.PillowWriter (Pillow is a matplotlib dependency)."""
    from matplotlib.animation import PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frames = _snapshot_indices(len(t), min(SIM_GIF_FRAMES, len(t)))
    xlim, ylim = _shape_limits(r, z)
    # Figure sized to the (equal-aspect) data box: 2.6 inches of axes height.
    aspect = (xlim[1] - xlim[0]) / (ylim[1] - ylim[0])
    width = min(max(2.6 * aspect, 2.6), 9.0)
    fig = Figure(figsize=(width + 0.9, 2.6 + 0.9))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.7 / (width + 0.9), 0.55 / 3.5, width / (width + 0.9), 2.6 / 3.5))
    ax.axhline(0.0, color="k", lw=1.5)
    (line,) = ax.plot([], [], "C0-", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("r (µm)")
    ax.set_ylabel("z (µm)")
    label = fig.suptitle("", fontsize=9)
    fps = max(4, min(15, len(frames) // 6))
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, str(path), dpi=80):
        for i in frames:
            line.set_data(*_outline(r[i], z[i]))
            label.set_text(f"{title}\nt = {t[i]:6.1f} s   contact area {area[i]:6.1f} µm²")
            writer.grab_frame()


def write_outputs(out, traj, t_save, model, params, shifts, title):
    """trajectory.csv, shapes.npz, area.png, tension_protrusion.png, shapes.png, spreading.gif.

    Only the save times the run reached are written. With shifts, the shapes are those of the
    first shift (all shifts are in shapes.npz as r_shifts, z_shifts).
    """
    cols = _csv_columns(traj, t_save, model, shifts)
    n = len(cols[0][1])
    write_csv(out / "trajectory.csv", cols)
    r, z = np.asarray(traj.r), np.asarray(traj.z)
    extra = {}
    if r.ndim == 3:
        extra = {"r_shifts": r[:, :n], "z_shifts": z[:, :n], "site_shift": np.asarray(shifts)}
        r, z = r[0], z[0]
    area0 = np.asarray(traj.contact_area)
    area0 = area0[0] if area0.ndim == 2 else area0
    np.savez(out / "shapes.npz", t=np.asarray(t_save)[:n], r=r[:n], z=z[:n], **extra)
    files = ["trajectory.csv", "shapes.npz"]
    if n >= 2:
        _plot_area(out / "area.png", cols, title)
        _plot_tension_protrusion(out / "tension_protrusion.png", cols, title)
        _plot_shapes(out / "shapes.png", t_save[:n], r[:n], z[:n], title)
        _write_gif(out / "spreading.gif", t_save[:n], r[:n], z[:n], area0[:n], title)
        files += ["area.png", "tension_protrusion.png", "shapes.png", "spreading.gif"]
    return files


def _cmd_simulate(args, parser):
    from .models import get_model
    from .timeloop import Config, STATUS_MESSAGES

    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f"--out {out}: exists and is not a directory")
    model = get_model(args.model)
    try:
        params = simulation_params(model, args.set or (), args.density)
        shifts = None
        if args.shifts is not None:
            if not model.name.startswith("discrete"):
                raise SimulateError(f"--shifts applies to the discrete models, not {model.name!r}")
            if any(str(a).partition("=")[0].strip() == "site_shift" for a in args.set or ()):
                raise SimulateError("--shifts sets site_shift = k/K itself; drop --set site_shift")
            shifts = np.arange(args.shifts) / args.shifts
            if args.shifts > 1:
                params = params.replace(site_shift=jnp.asarray(shifts))
            else:
                params = params.replace(site_shift=0.0)
    except ValueError as e:
        print(f"jaxspread simulate: error: {e}", file=sys.stderr)
        return 2
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        parser.error(f"--out {out}: cannot create the directory ({e.strerror})")

    n_save = args.n_save if args.n_save is not None else default_n_save(args.t_end)
    batched = shifts is not None and len(shifts) > 1
    n_free = args.n_free if args.n_free is not None else Config().n_free
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4), max_steps=args.max_steps)
    max_steps = config.budget(args.t_end)
    config = dataclasses.replace(config, progress=max(1, round(max_steps / SIM_PROGRESS_LINES)))
    t_save = np.linspace(0.0, args.t_end, n_save)
    what = f"{len(shifts)} site shifts in one vmap" if batched else "one run"
    print(
        f"jaxspread simulate: model {model.name}, µ = {float(params.mu):g} Pa·s, "
        f"ρ_l = {float(params.rho_l):g} µm⁻², 0–{args.t_end:g} s ({n_save} saves), "
        f"{what}; n_free = {config.n_free}, max_steps = {max_steps}; compiling…",
        flush=True,
    )
    # A vmapped run pays for its whole (tight, default) step budget: retry once if it runs out.
    traj, compile_s, run_s, config = run_batch(
        params, model, t_save, config, batch_fields=("site_shift",) if batched else (),
        retries=1 if args.max_steps is None else 0,
    )
    max_steps = config.budget(args.t_end)
    code = int(np.max(traj.status))
    text = STATUS_MESSAGES.get(code, f"status {code}")
    if code:
        text += f" (at t = {float(np.min(traj.fail_time)):.3f} s)"
    uses_density = model.adhesion or model.name.startswith("discrete")
    title = f"{model.name}, ρ_l = {float(params.rho_l):g} µm⁻²" if uses_density else model.name
    files = write_outputs(out, traj, t_save, model, params, shifts, title)
    cols = dict(_csv_columns(traj, t_save, model, shifts))
    final_area = cols["contact_area_um2"][-1] if len(cols["time_s"]) else float("nan")
    final_t = cols["time_s"][-1] if len(cols["time_s"]) else float("nan")
    steps = np.asarray(traj.steps)
    steps_text = f"{int(steps)}" if steps.ndim == 0 else f"{int(steps.min())}–{int(steps.max())}"
    summary = {
        "model": model.name,
        "parameters": {k: np.asarray(getattr(params, k)).tolist() for k in _param_names()},
        "config": {"n_free": config.n_free, "n_disk": config.n_disk, "max_steps": max_steps},
        "t_end_s": args.t_end,
        "n_save": n_save,
        "site_shifts": None if shifts is None else shifts.tolist(),
        "status": code,
        "message": text,
        "steps": steps.tolist(),
        "volume_correction_max": float(np.max(traj.volume_correction)),
        "final_time_s": float(final_t),
        "final_contact_area_um2": float(final_area),
        "compile_s": compile_s,
        "run_s": run_s,
        "files": files + ["summary.json"],
    }
    with open(out / "summary.json", "w") as fh:
        json.dump(summary, fh, indent=2, ensure_ascii=False)
    print(
        f"done: {steps_text} steps, {compile_s:.1f} s compile + {run_s:.1f} s run; "
        f"contact area {final_area:.2f} µm² at t = {final_t:g} s; status: {text}",
        flush=True,
    )
    print(f"wrote {', '.join(files + ['summary.json'])} to {out}", flush=True)
    if code:
        hint = " (raise --max-steps)" if code == 3 else ""
        print(f"jaxspread simulate: error: the run stopped early: {text}{hint}", file=sys.stderr)
        return 1
    return 0


def _param_names():
    from .params import names

    return names()


def _add_simulate(subparsers):
    p = subparsers.add_parser(
        "simulate",
        help="simulate one model version; write trajectory.csv, shapes.npz, PNGs and a GIF",
        description="Simulate the spreading of one cell (units: µm, s, Pa, mN/m, µm⁻²) and write "
        "DIR/trajectory.csv, DIR/shapes.npz, DIR/summary.json, area.png, tension_protrusion.png, "
        "shapes.png and spreading.gif. Exit status 1 if the run stopped early (what was "
        "computed is still written), 2 for bad options.",
    )
    p.add_argument("--model", required=True, choices=SIM_MODELS, help="model version")
    p.add_argument(
        "--set",
        action="append",
        metavar="NAME=VALUE",
        help="set a parameter of jaxspread.Params (repeatable), e.g. --set s0=0.4; µ defaults to "
        "the model's viscosity (200 Pa·s Brownian, 1660 Pa·s otherwise)",
    )
    p.add_argument("--density", type=float, metavar="RHO",
                   help="ligand density ρ_l (µm⁻²; same as --set rho_l=RHO; default 1000)")
    p.add_argument("--t-end", type=_positive_float, default=200.0, metavar="S",
                   help="simulated time (s; default: %(default)g)")
    p.add_argument("--n-save", type=_int_at_least(2), metavar="K",
                   help="number of save times from 0 to --t-end (default: "
                   "one per second, at least 21 and at most 201)")
    p.add_argument("--shifts", type=_int_at_least(1), metavar="K",
                   help="discrete models: average over K lateral shifts of the ligand rings, "
                   "site_shift = k/K, in one vmap")
    p.add_argument("--max-steps", type=_int_at_least(1), metavar="N",
                   help="step budget (length of the scan; default: 30 steps per simulated "
                   "second, 100 for brownian, + 2 per save, at least 4000; with --shifts > 1 a "
                   "tight estimate, doubled once if it runs out, since a vmapped run pays for "
                   "every step of its budget)")
    p.add_argument("--n-free", type=_int_at_least(8), metavar="N",
                   help="free-surface elements (default: Config's 48)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory (created if needed)")
    p.set_defaults(handler=lambda args: _cmd_simulate(args, p))


def build_parser():
    parser = argparse.ArgumentParser(
        prog="jaxspread",
        description="Differentiable axisymmetric Stokes simulator of immune-cell spreading "
        "(units: µm, s, Pa, mN/m).",
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from fitting.cli import add_demo, add_fit

    add_demo(subparsers)
    add_fit(subparsers)
    _add_simulate(subparsers)
    _add_solver_demo(subparsers)
    return parser


def main(argv=None):
    """Entry point of the `jaxspread` console script; returns the exit status."""
    jax.config.update("jax_enable_x64", True)
    args = build_parser().parse_args(argv)
    return args.handler(args)
