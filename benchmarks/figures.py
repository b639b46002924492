"""Regenerate the paper's simulation figures 3B, 5B, 5D, 6A and 7B as PNGs (< 300 kB each).

- `fig3b_brownian.png`: Brownian zipper, contact area against time for ρ_l = 100, 300, 1000,
  3000, 10⁴ µm⁻² over 400 s, with the Young–Dupré equilibrium areas (Eq 10, tension of Eq 1 at the
  cap's area, γ = (7π/12)σ_oρ_lD0³) as dashed lines.
- `fig5b_protrusive.png`: protrusive zipper without adhesion, contact area against time, 200 s.
- `fig5d_shapes.png`: protrusive zipper, shapes at 120 s for s0 = 0.4, 0.8, 2.0 µm with
  σ_prot,max = 2800 Pa·µm / s0 (σ_prot,max·s0 = 2.8 mN/m), whole cell and the lamella.
- `fig6a_protrusive_adhesion.png`: protrusive zipper with continuum adhesion for the five
  densities of 3B, 200 s, with the protrusion-only curve of 5B dashed.
- `fig7b_discrete.png`: protrusive zipper with discrete adhesion sites, ρ_l = 30, 100, 1000,
  10⁴ µm⁻², each the mean of 4 lateral shifts of the ligand rings (site_shift = k/4), 200 s.
Also `figures.json`: per figure the runs' status, steps, final areas and wall time.

Batching: each figure is one model and one compile; its members (densities, s0 values, shifts)
are a batch of `Params` whose batched fields are arrays.
- `--batch vmap`: one `jaxspread.simulate` of the whole batch (one `vmap`): every member pays
  for the steps of the slowest (a finished member's step becomes a select).
- `--batch loop`: `jaxspread.simulate` once per member (one compile; the parameters are traced
  arguments), each member paying only for its own steps.
- `--batch auto` (default): loop on a CPU backend, vmap otherwise. On a CPU a vmap costs the same
  per member-step as single runs (measured: 11–14 ms either way on 2 cores), so it can only lose:
  ~3× for Fig 3B, whose members' step counts differ ~25× (the Brownian zipper at 10⁴ µm⁻² needs
  ~30,000 steps for 400 s, at 100 µm⁻² ~1,200), ~1.5× for 6A and 7B. vmap is there for
  accelerators and for one compile.

`--fast`: 30 s runs, two densities (two shifts for 7B), shapes at 30 s: a check that everything
works (a few minutes); it prints an estimate of the full run's time from its own per-step cost.
`--quick`: a smoke test of the same code paths: `--fast`'s members, 3 s runs on 8 + 4 elements,
written to `./figures-quick` unless `--out` is given.

Usage::

    python benchmarks/figures.py [--out docs/figures] [--fast] [--quick] [--batch auto|vmap|loop]
                                 [--only 3B,5B,5D,6A,7B]
"""

import argparse
import json
import math
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread.app import plotting
from jaxspread.app.output import OutputError, prepare_out_dir, write_json

DENSITIES_CONTINUUM = (100.0, 300.0, 1000.0, 3000.0, 10000.0)
DENSITIES_DISCRETE = (30.0, 100.0, 1000.0, 10000.0)
SHIFTS = 4
S0_VALUES = (0.4, 0.8, 2.0)
PROTRUSION_TIMES_S0 = 2800.0  # σ_prot,max·s0 in Pa·µm (2.8 mN/m), Fig 5D
SHAPE_TIME = 120.0
FIGURES = ("3B", "5B", "5D", "6A", "7B")

# Steps taken at the default Config (measured on this project's 2-core CPU, jax 0.10.1): the
# worst member of each full figure's batch per simulated second, used for the progress interval
# and the full-run estimate. Brownian 400 s: 1165 (100 µm⁻²), 11983 (3000), 29869 (10⁴);
# protrusive 200 s: 2538–2615; protrusive-adhesion 200 s at 10⁴: 5144; discrete 200 s: 2051 (30)
# to 2833 (10⁴). Each save time adds a step boundary (+ n_save).
WORST_STEPS_PER_SECOND = {
    "brownian": 75.0,
    "protrusive": 14.0,
    "protrusive-adhesion": 26.0,
    "discrete": 14.5,
}
# Sum over the full figure's members of their steps (the cost of --batch loop), same source;
# the densities not measured are interpolated (Brownian 300, 1000 µm⁻²; protrusive-adhesion
# below 10⁴ µm⁻²).
FULL_STEPS_SUM = {"3B": 1165 + 3000 + 6000 + 11983 + 29869, "5B+5D": 4 * 2700,
                  "6A": 2700 + 2900 + 3300 + 4000 + 5144, "7B": 4 * (2051 + 2200 + 2551 + 2833)}


def _log(msg):
    print(msg, flush=True)


def _save_times(t_end, spacing):
    n = int(round(t_end / spacing)) + 1
    return np.linspace(0.0, t_end, n)


def _worst_steps(model_name, t_end, n_save):
    """Steps of a figure's slowest member (a vmapped batch runs until its last member is done)."""
    return WORST_STEPS_PER_SECOND[model_name] * t_end + n_save


def run_members(model, params, fields, t_save, mode, label, sizes=None):
    """Simulate a batch of Params (fields in `fields` are 1-D arrays) as one vmap or a loop.

    `sizes`: optional `Config` fields (e.g. n_free, n_disk).

    **Returns:** (stacked trajectory of numpy arrays, unreached save times NaN; info dict).
    """
    import equinox as eqx

    import jaxspread

    size = int(np.size(getattr(params, fields[0])))
    n_save = len(t_save)
    progress = max(1, int(round(_worst_steps(model.name, float(t_save[-1]), n_save) / 10)))
    config = jaxspread.Config(progress=progress, **(sizes or {}))
    _log(f"[{label}] {model.name}: {size} members, 0–{t_save[-1]:g} s, {n_save} saves, "
         f"--batch {mode}; compiling…")
    t0 = time.perf_counter()
    if mode == "vmap":
        traj = jaxspread.simulate(params, model, t_save, config)
    else:
        results = []
        for i in range(size):
            member = eqx.tree_at(
                lambda p: tuple(getattr(p, f) for f in fields), params,
                tuple(float(np.asarray(getattr(params, f))[i]) for f in fields),
            )
            desc = ", ".join(f"{f} = {float(np.asarray(getattr(params, f))[i]):g}" for f in fields)
            _log(f"  member {i + 1}/{size}: {desc}")
            results.append(jaxspread.simulate(member, model, t_save, config))
        traj = jax.tree_util.tree_map(lambda *a: np.stack(a), *results)
    wall = time.perf_counter() - t0
    steps = np.asarray(traj.steps)
    member_steps = size * int(steps.max()) if mode == "vmap" else int(steps.sum())
    status = np.asarray(traj.status)
    info = {
        "model": model.name,
        "members": size,
        "batch": mode,
        "steps": steps.tolist(),
        "status": status.tolist(),
        "wall_s": round(wall, 2),
        "ms_per_member_step": round(1e3 * wall / max(member_steps, 1), 3),
    }
    bad = [i for i, s in enumerate(status) if s]
    msg = "ok" if not bad else f"{len(bad)} member(s) stopped early ({traj.message()})"
    _log(f"[{label}] done: steps {info['steps']}, {wall:.1f} s with compilation; {msg}")
    return traj, info


def _density_label(rho):
    return f"ρ_l = {rho:g} µm⁻² ({100 * rho / 1e4:g} %)"


def plot_3b(path, t_save, traj, densities, young_dupre):
    fig = plotting.figure((8.0, 4.4))
    ax = fig.subplots()
    area = traj.contact_area
    for i, rho in enumerate(densities):
        ax.plot(t_save, area[i], color=f"C{i}", lw=1.8, label=_density_label(rho))
        ax.axhline(young_dupre[i], color=f"C{i}", ls="--", lw=1)
    ax.plot([], [], "k--", lw=1, label="Young–Dupré equilibrium (Eq 10)")
    plotting.area_axes(ax, t_save[-1], "Fig 3B: Brownian zipper (µ = 200 Pa·s)")
    # Outside the axes: inside, it would hide the low-density plateaus and their dashed lines.
    fig.legend(fontsize=8, loc="outside right center")
    fig.savefig(path, dpi=120)


def plot_5b(path, t_save, area):
    fig = plotting.figure()
    ax = fig.subplots()
    ax.plot(t_save, area, "C0-", lw=2, label="protrusive zipper, no adhesion stress")
    slope = np.gradient(area, t_save)
    k = int(np.nanargmax(slope))
    ax.plot(t_save[k], area[k], "ko", ms=4,
            label=f"max slope {slope[k]:.2f} µm²/s at t = {t_save[k]:.0f} s")
    plotting.area_axes(ax, t_save[-1],
                       "Fig 5B: protrusive zipper (µ = 1660 Pa·s, s0 = 0.8 µm, σ_prot,max = 3529 Pa)")
    ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=120)


def plot_5d(path, t_shape, r, z, s0_values, sigmas):
    fig = plotting.figure((8.0, 6.0))
    ax, zoom = fig.subplots(2, 1, height_ratios=[1.0, 1.2])
    for i, (s0, sig) in enumerate(zip(s0_values, sigmas)):
        x, y = plotting.outline(r[i], z[i])
        ax.plot(x, y, color=f"C{i}", lw=1.6,
                label=f"s0 = {s0:g} µm, σ_prot,max = {sig:.0f} Pa")
        zoom.plot(x, y, color=f"C{i}", lw=1.6)
    for a in (ax, zoom):
        a.axhline(0.0, color="k", lw=1.5)
        a.set_aspect("equal")
        a.set_ylabel("z (µm)")
        a.grid(alpha=0.3)
    half = 1.04 * float(np.max(r))
    ax.set_xlim(-half, half)
    ax.set_ylim(-0.2, 1.08 * float(np.max(z)))
    ax.set_title(f"Fig 5D: shapes at t = {t_shape:g} s (σ_prot,max·s0 = 2.8 mN/m)", fontsize=10)
    rc = float(np.max(r[:, -1]))
    zoom.set_xlim(rc - 5.0, rc + 0.4)
    zoom.set_ylim(-0.1, 2.6)
    zoom.set_xlabel("r (µm)")
    zoom.set_title("the lamella near the contact line (right half)", fontsize=10)
    fig.legend(loc="outside lower center", ncol=3, fontsize=8)
    fig.savefig(path, dpi=120)


def plot_6a(path, t_save, traj, densities, t_ref, area_ref):
    fig = plotting.figure()
    ax = fig.subplots()
    area = traj.contact_area
    for i, rho in enumerate(densities):
        ax.plot(t_save, area[i], color=f"C{i}", lw=1.8, label=_density_label(rho))
    if area_ref is not None:
        ax.plot(t_ref, area_ref, "k--", lw=1.5, label="protrusion only (Fig 5B)")
    plotting.area_axes(ax, t_save[-1], "Fig 6A: protrusive zipper with continuum adhesion")
    ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=120)


def plot_7b(path, t_save, traj, densities, shifts):
    fig = plotting.figure()
    ax = fig.subplots()
    area = traj.contact_area.reshape(len(densities), shifts, -1)
    for i, rho in enumerate(densities):
        ax.fill_between(t_save, np.min(area[i], axis=0), np.max(area[i], axis=0),
                        color=f"C{i}", alpha=0.2, lw=0)
        ax.plot(t_save, np.mean(area[i], axis=0), color=f"C{i}", lw=1.8,
                label=f"ρ_l = {rho:g} µm⁻²")
    ax.fill_between([], [], [], color="0.5", alpha=0.3, label=f"range over {shifts} site shifts")
    plotting.area_axes(ax, t_save[-1],
                       f"Fig 7B: discrete adhesion sites (mean of {shifts} lateral shifts)")
    ax.legend(fontsize=8, loc="lower right")
    fig.savefig(path, dpi=120)


def young_dupre_areas(params, densities):
    """Eq 10 equilibrium areas (µm²): γ = (7π/12)σ_oρ_lD0³ (Pa·µm), τ of Eq 1 at the cap's area."""
    from jaxspread.physics import analytic, laws

    out = []
    for rho in densities:
        gamma = 7 * math.pi / 12 * params.sigma_o * rho * params.D0**3
        out.append(analytic.young_dupre_contact_area(gamma, params.volume0, laws.tension,
                                                     params.cell_area0))
    return out


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", help="output folder (docs/figures; --quick: ./figures-quick)")
    parser.add_argument("--fast", action="store_true",
                        help="30 s runs, two densities / two shifts: a quick check")
    parser.add_argument("--quick", action="store_true",
                        help="smoke test: --fast's members, 3 s runs on 8 + 4 elements")
    parser.add_argument("--batch", choices=("auto", "vmap", "loop"), default="auto",
                        help="how each figure's members run (see the module docstring)")
    parser.add_argument("--only", default=",".join(FIGURES),
                        help="comma-separated subset of %(default)s")
    args = parser.parse_args(argv)
    only = [s.strip().upper() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(only) - set(FIGURES))
    if unknown:
        parser.error(f"--only: unknown figure(s) {', '.join(unknown)}; choose from {FIGURES}")
    try:
        out, _ = prepare_out_dir(args.out or ("figures-quick" if args.quick else "docs/figures"))
    except OutputError as e:
        parser.error(str(e))

    import jaxspread

    backend = jax.default_backend()
    sizes = {"n_free": 8, "n_disk": 4} if args.quick else None
    if args.quick:
        cont, disc, shifts = (300.0, 3000.0), (100.0, 10000.0), 2
        t_brownian, t_other, spacing_b, spacing = 3.0, 3.0, 1.0, 1.0
        t_shape = 3.0
    elif args.fast:
        cont, disc, shifts = (300.0, 3000.0), (100.0, 10000.0), 2
        t_brownian, t_other, spacing_b, spacing = 30.0, 30.0, 1.0, 1.0
        t_shape = 30.0
    else:
        cont, disc, shifts = DENSITIES_CONTINUUM, DENSITIES_DISCRETE, SHIFTS
        t_brownian, t_other, spacing_b, spacing = 400.0, 200.0, 2.0, 1.0
        t_shape = SHAPE_TIME

    def mode_for(fig):
        if args.batch != "auto":
            return args.batch
        return "loop" if backend == "cpu" else "vmap"

    kind = "quick" if args.quick else "fast" if args.fast else "full"
    _log(f"figures {', '.join(only)} → {out} ({kind}; backend "
         f"{backend}, {jax.device_count()} device(s))")
    t_all = time.perf_counter()
    report = {"fast": args.fast, "quick": args.quick, "backend": backend, "figures": {}}
    failed = False

    if "3B" in only:
        model = jaxspread.get_model("brownian")
        t_save = _save_times(t_brownian, spacing_b)
        params = jaxspread.Params(mu=model.viscosity, rho_l=jnp.asarray(cont))
        traj, info = run_members(model, params, ["rho_l"], t_save, mode_for("3B"), "3B", sizes)
        yd = young_dupre_areas(jaxspread.Params(), cont)
        plot_3b(out / "fig3b_brownian.png", t_save, traj, cont, yd)
        info["final_area_um2"] = np.round(traj.contact_area[:, -1], 2).tolist()
        info["young_dupre_area_um2"] = np.round(yd, 2).tolist()
        info["densities_per_um2"] = list(cont)
        report["figures"]["3B"] = info
        failed |= any(info["status"])

    area_5b = None
    if "5B" in only or "5D" in only or "6A" in only:
        # One protrusive batch: the default parameters (5B, and 6A's dashed curve) and the three
        # s0 values of 5D at σ_prot,max = 2800 Pa·µm / s0.
        model = jaxspread.get_model("protrusive")
        t_save = _save_times(t_other, spacing)
        # Without 5D only the default member is needed (6A's dashed curve or 5B).
        s0_series = S0_VALUES if "5D" in only else ()
        label_5b = "5B+5D" if "5D" in only else "5B"
        s0 = (0.8,) + s0_series
        sigma = (jaxspread.Params().sigma_prot_max,)
        sigma += tuple(PROTRUSION_TIMES_S0 / s for s in s0_series)
        params = jaxspread.Params(mu=model.viscosity, s0=jnp.asarray(s0),
                                  sigma_prot_max=jnp.asarray(sigma))
        traj, info = run_members(model, params, ["s0", "sigma_prot_max"], t_save,
                                 mode_for("5B"), label_5b, sizes)
        area = traj.contact_area
        area_5b, t_5b = area[0], t_save
        if "5B" in only:
            plot_5b(out / "fig5b_protrusive.png", t_save, area_5b)
        k = int(np.argmin(np.abs(t_save - t_shape)))
        reached = np.isfinite(traj.t)[1:, k]
        if "5D" in only and np.all(reached):
            plot_5d(out / "fig5d_shapes.png", t_save[k], np.asarray(traj.r)[1:, k],
                    np.asarray(traj.z)[1:, k], S0_VALUES, sigma[1:])
        elif "5D" in only:
            _log(f"[5D] not drawn: a member did not reach t = {t_save[k]:g} s")
        info["s0_um"], info["sigma_prot_max_Pa"] = list(s0), [round(s, 1) for s in sigma]
        info["final_area_um2"] = np.round(area[:, -1], 2).tolist()
        info["shape_time_s"] = float(t_save[k])
        info["height_at_shape_time_um"] = np.round(np.asarray(traj.z)[:, k, 0], 3).tolist()
        report["figures"][label_5b] = info
        failed |= any(info["status"])

    if "6A" in only:
        model = jaxspread.get_model("protrusive-adhesion")
        t_save = _save_times(t_other, spacing)
        params = jaxspread.Params(mu=model.viscosity, rho_l=jnp.asarray(cont))
        traj, info = run_members(model, params, ["rho_l"], t_save, mode_for("6A"), "6A", sizes)
        plot_6a(out / "fig6a_protrusive_adhesion.png", t_save, traj, cont, t_5b, area_5b)
        info["final_area_um2"] = np.round(traj.contact_area[:, -1], 2).tolist()
        info["densities_per_um2"] = list(cont)
        report["figures"]["6A"] = info
        failed |= any(info["status"])

    if "7B" in only:
        model = jaxspread.get_model("discrete")
        t_save = _save_times(t_other, spacing)
        rho = np.repeat(disc, shifts)
        shift = np.tile(np.arange(shifts) / shifts, len(disc))
        params = jaxspread.Params(mu=model.viscosity, rho_l=jnp.asarray(rho),
                                  site_shift=jnp.asarray(shift))
        traj, info = run_members(model, params, ["rho_l", "site_shift"], t_save, mode_for("7B"),
                                 "7B", sizes)
        plot_7b(out / "fig7b_discrete.png", t_save, traj, disc, shifts)
        final = traj.contact_area[:, -1].reshape(len(disc), shifts)
        info["final_area_mean_um2"] = np.round(final.mean(axis=1), 2).tolist()
        info["densities_per_um2"], info["shifts"] = list(disc), shifts
        report["figures"]["7B"] = info
        failed |= any(info["status"])

    wall = time.perf_counter() - t_all
    report["wall_s"] = round(wall, 1)
    if args.fast and not args.quick:
        report["full_run_estimate_s"] = round(_estimate_full(report), 0)
    previous = out / "figures.json"
    if previous.exists() and not (args.fast or args.quick):
        # Keep the entries of figures not regenerated in this run (e.g. --only 3B).
        try:
            earlier = json.loads(previous.read_text())
        except (OSError, ValueError):
            earlier = {}
        if not earlier.get("fast", True):
            report["figures"] = {**earlier.get("figures", {}), **report["figures"]}
    write_json(out / "figures.json", report)
    for path in sorted(out.glob("fig*.png")):
        size_kb = path.stat().st_size / 1024
        _log(f"  {path} ({size_kb:.0f} kB){'  OVER 300 kB' if size_kb > 300 else ''}")
    _log(f"all done in {wall:.0f} s ({wall / 60:.1f} min)")
    if "full_run_estimate_s" in report:
        est = report["full_run_estimate_s"]
        _log(f"estimated full run on this machine: {est / 60:.0f} min with the default --batch "
             f"auto (from this run's ms per member-step and the measured step counts)")
    if failed:
        _log("warning: some runs stopped early (see figures.json)")
        return 1
    return 0


def _estimate_full(report):
    """Seconds for the full run: measured ms per member-step × the full runs' member-steps (an
    upper bound: the measured cost per step includes the compilation)."""
    per_step = {k: v["ms_per_member_step"] * 1e-3 for k, v in report["figures"].items()}
    total = 0.0
    full = {
        "3B": ("brownian", 400.0, 201, len(DENSITIES_CONTINUUM)),
        "5B+5D": ("protrusive", 200.0, 201, 4),
        "6A": ("protrusive-adhesion", 200.0, 201, len(DENSITIES_CONTINUUM)),
        "7B": ("discrete", 200.0, 201, len(DENSITIES_DISCRETE) * SHIFTS),
    }
    for key, (name, t_end, n_save, members) in full.items():
        if key not in per_step:
            continue
        if report["figures"][key]["batch"] == "vmap":
            steps = members * _worst_steps(name, t_end, n_save)
        else:
            steps = FULL_STEPS_SUM[key] + members * n_save
        total += per_step[key] * steps
    return total


if __name__ == "__main__":
    sys.exit(main())
