"""Resolution study of the Brownian zipper's equilibrium: the force form (Eq 6) vs the energy form.

    python benchmarks/adhesion_resolution.py [--forms force,energy] [--densities 100,300,1000,10000]
        [--elements 24,32,48,64] [--t-end 400] [--out adhesion_resolution.json] [--quick]

For each adhesion form (`brownian(adhesion=...)`), ligand density and free-surface element count
(Chebyshev grading, the finest spacing at the contact line: 28, 16, 7, 4 nm at 24, 32, 48, 64
elements on the resting cell) it runs the Brownian zipper (µ = 200 Pa·s) to `--t-end` and
prints, at the end: the contact area, its ratio to Young–Dupré (Eq 10 with the tension law), the
rate dA/dt over the last 10 % of the run, the node spacing at the contact line, the angle at which
the membrane meets the substrate, and the largest tangential velocity of the free surface within
0.5 µm of the contact line (the residual corner flow: the Stokes velocity of the final shape under
its own traction). The energy form is skipped where its Young–Dupré equilibrium is out of its
reach (`AdhesionEnergy.check_equilibrium`). Each (form, elements) pair is one batch over the
densities. Rows are printed (and written to `--out`) as they finish. `--quick`: 8 and 12
elements, 20 s, densities 100 and 300.
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Config, Params, get_model, simulate, stack_params
from jaxspread.numerics import geometry as geo
from jaxspread.physics import laws
from jaxspread.physics.adhesion import adhesion_energy_density
from jaxspread.physics.analytic import young_dupre_contact_area
from jaxspread.physics.models import Frozen
from jaxspread.numerics.stokes import mixed_system
from jaxspread.simulation.timeloop import Stepper


def corner_flow(stepper, params, r, z, tension):
    """Largest tangential speed (µm/s) of the free surface within 0.5 µm of the contact line."""
    seg = stepper.seg
    r, z = jnp.asarray(r), jnp.asarray(z)
    spectral, local = stepper.model.tractions(seg, params, Frozen(tension, 0.0, r[-1]))
    fr, fz = spectral(r, z)
    if local is not None:
        ar, az = local(r, z)
        fr, fz = fr + ar, fz + az
    (ur, uz), _ = mixed_system(stepper.boundary, r, z).solve((fr, fz), params.mu)
    nr, nz = geo.node_normals(seg, r, z)
    tangential = np.abs(np.asarray(ur * nz - uz * nr))
    s = np.asarray(geo.arc_length(seg, r, z))
    near = (s[-1] - s < 0.5) & (np.arange(s.size) < s.size - 1)
    return float(np.max(tangential[near]))


def contact_angle(r, z):
    """Angle (degrees) between the substrate and the last free-surface element's chord."""
    return float(np.degrees(np.arctan2(z[-2] - z[-1], r[-1] - r[-2]) % np.pi))


def young_dupre(params):
    gamma = float(adhesion_energy_density(params.rho_l, params.sigma_o, params.D0))
    return young_dupre_contact_area(gamma, params.volume0, laws.tension, params.cell_area0)


def study(form, densities, n_free, t_end):
    model = get_model("brownian", adhesion=form)
    members = []
    for rho in densities:
        p = Params(mu=200.0, rho_l=rho)
        try:
            model.check(p)
            members.append(p)
        except ValueError as e:
            print(f"  skip {form} at {rho:g}: {e}")
    if not members:
        return []
    config = Config(n_free=n_free, n_disk=max(n_free // 2, 4))
    t_save = np.linspace(0.0, t_end, 41)
    start = time.perf_counter()
    traj = simulate(stack_params(members), model, t_save, config)
    wall = time.perf_counter() - start
    stepper = Stepper(model, config)
    rows = []
    for i, p in enumerate(members):
        a = np.asarray(traj.contact_area[i])
        r, z = np.asarray(traj.r[i, -1]), np.asarray(traj.z[i, -1])
        ok = bool(np.isfinite(a[-1]))
        s = np.asarray(geo.arc_length(stepper.seg, jnp.asarray(r), jnp.asarray(z))) if ok else None
        yd = young_dupre(p)
        rows.append({
            "form": form, "rho_l": float(p.rho_l), "n_free": n_free, "t_end": t_end,
            "area": float(a[-1]), "young_dupre": yd, "ratio": float(a[-1] / yd),
            "rate": float((a[-1] - a[-5]) / (t_save[-1] - t_save[-5])),
            "spacing_nm": float(1000 * (s[-1] - s[-2])) if ok else None,
            "angle_deg": contact_angle(r, z) if ok else None,
            "corner_flow_nm_s": 1000 * corner_flow(stepper, p, r, z, float(traj.tension[i, -1])) if ok else None,
            "status": int(traj.status[i]), "steps": int(traj.steps[i]), "wall_s": wall,
        })
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--forms", default="force,energy")
    ap.add_argument("--densities", default="100,300,1000,10000")
    ap.add_argument("--elements", default="24,32,48,64")
    ap.add_argument("--t-end", type=float, default=400.0)
    ap.add_argument("--out")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    densities = [float(x) for x in args.densities.split(",")]
    elements = [int(x) for x in args.elements.split(",")]
    t_end = args.t_end
    if args.quick:
        densities, elements, t_end = [100.0, 300.0], [8, 12], 20.0
    rows = []
    print("| form | ρ_l (µm⁻²) | elements | spacing at contact (nm) | A_c (µm²) | / Young–Dupré | dA/dt (µm²/s) "
          "| angle (°) | corner flow (nm/s) | status | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for form in args.forms.split(","):
        for n in elements:
            for row in study(form, densities, n, t_end):
                rows.append(row)
                fmt = (lambda v, f: "—" if v is None else format(v, f))
                print(f"| {form} | {row['rho_l']:g} | {n} | {fmt(row['spacing_nm'], '.1f')} | {row['area']:.2f} | "
                      f"{row['ratio']:.4f} | {row['rate']:.2e} | {fmt(row['angle_deg'], '.1f')} | "
                      f"{fmt(row['corner_flow_nm_s'], '.1f')} | {row['status']} | {row['wall_s']:.0f} |", flush=True)
                if args.out:
                    with open(args.out, "w") as f:
                        json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
