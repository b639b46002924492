"""Per-step diagnosis of the Brownian zipper at high ligand density (issue 27).

    python benchmarks/brownian_top_density.py [--density 10000] [--t-end 150] [--n-free 24]
        [--adhesion force] [--courant 0.15] [--dt-max 1.0] [--advection contact|full] [--out run.npz]
        [--every 1] [--quick]
    python benchmarks/brownian_top_density.py --figure out.png LABEL=run.npz [LABEL=run.npz ...]

Steps `timeloop.Stepper.advance` one at a time (jitted) and records, per accepted step: t, Δt,
the contact radius, the spacing of the last free-surface element h_N, the heights of the last
few nodes above the substrate, the normal adhesion stress there and its stiffness ∂σ_z/∂z, the
contact-line advance per step in units of h_N, and the step fraction (retries). Writes them to
`--out` (npz) and prints a line every `--every` × 100 steps. `--advection full` advects every node
with its full velocity (Eq 20), as before `timeloop.contact_advection`: the "before" of
docs/numerics.md §8. `--figure` draws recorded runs side by side.
"""

import argparse
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxspread import Config, Params, get_model
from jaxspread.numerics import geometry as geo  # noqa: E402
from jaxspread.numerics.stepping import SemiImplicit  # noqa: E402
from jaxspread.simulation.timeloop import Stepper, _diagnostics  # noqa: E402

K_NODES = 6  # nodes next to the contact line that are recorded


def probe(stepper, params, state):
    """Quantities near the contact line of one state (arrays)."""
    seg = stepper.seg
    r, z = state.r, state.z
    s = geo.arc_length(seg, r, z)
    h = jnp.diff(s)
    diag = _diagnostics(seg, r, z, params)
    from jaxspread.physics.models import Frozen

    _, local = stepper.model.tractions(seg, params, Frozen(diag["tension"], 0.0, r[-1]))
    out = {"r": r, "z": z, "h_last": h[-1], "h_min": jnp.min(h), "z_near": z[-K_NODES:], "r_near": r[-K_NODES:],
           "s_near": s[-1] - s[-K_NODES:], "tension": diag["tension"], "volume": diag["volume"]}
    if local is not None:
        ar, az = local(r, z)
        _, (_, daz_dz) = jax.jvp(local, (r, z), (jnp.zeros_like(r), jnp.ones_like(z)))
        out["sigma_z"] = az[-K_NODES:]
        out["stiff_z"] = daz_dz[-K_NODES:]
    else:
        out["sigma_z"] = jnp.zeros(K_NODES)
        out["stiff_z"] = jnp.zeros(K_NODES)
    return out


def run(args):
    model = get_model(args.model, **({"adhesion": args.adhesion} if args.model in ("brownian",) else {}))
    config = Config(n_free=args.n_free, n_disk=max(4, args.n_free // 2), step=SemiImplicit(courant=args.courant),
                    dt_max=args.dt_max)
    params = Params(rho_l=float(args.density), mu=model.viscosity)
    stepper = Stepper(model, config)
    if args.advection == "full":
        stepper.normal_only = jnp.zeros_like(stepper.normal_only)
    t_end = jnp.asarray(args.t_end, float)
    advance = jax.jit(lambda s: stepper.advance(s, params, t_end)[0])
    look = jax.jit(lambda s: probe(stepper, params, s))
    state, _ = stepper.start(params)
    rows, t0 = [], time.time()
    n = 0
    while float(state.t) < args.t_end and int(state.status) == 0 and n < args.max_steps:
        new = advance(state)
        n += 1
        if float(new.t) > float(state.t):
            p = jax.device_get(look(new))
            rows.append({"t": float(new.t), "dt": float(new.t - state.t), "rc": float(new.r[-1]),
                         "fraction": float(new.fraction), **{k: np.asarray(v) for k, v in p.items()}})
        state = new
        if n % (100 * args.every) == 0:
            q = rows[-1]
            print(f"step {n:6d} t = {q['t']:9.4f} dt = {q['dt']:.2e} A_c = {np.pi * q['rc']**2:8.3f} "
                  f"h_N = {q['h_last'] * 1e3:6.2f} nm z_{{N-1}} = {q['z_near'][-2] * 1e3:7.3f} nm "
                  f"σ_z,N-1 = {q['sigma_z'][-2]:9.1f} Pa  k = {q['stiff_z'][-2]:.3g} Pa/µm "
                  f"({time.time() - t0:.0f} s)", flush=True)
    print(f"end: t = {float(state.t):.4f} s, status {int(state.status)}, fail_time {float(state.fail_time):.4f}, "
          f"{n} steps, {time.time() - t0:.0f} s", flush=True)
    data = {k: np.stack([row[k] for row in rows]) for k in rows[0]}
    data["status"] = int(state.status)
    data["final_r"], data["final_z"] = np.asarray(state.r), np.asarray(state.z)
    np.savez(args.out, **data)


def figure(runs, out):
    """Contact area, last-element spacing h_N and Δt per step of recorded runs (label=path.npz pairs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for label, path in runs:
        d = np.load(path)
        ax[0].plot(d["t"], np.pi * d["rc"] ** 2, label=label, lw=1)
        ax[1].semilogy(d["t"], d["h_last"] * 1e3, lw=0.4, alpha=0.6)
        ax[2].semilogy(d["t"], d["dt"], lw=0.4, alpha=0.6)
    ax[0].set(xlabel="t (s)", ylabel="contact area (µm²)")
    ax[1].set(xlabel="t (s)", ylabel="last element h_N (nm)")
    ax[2].set(xlabel="t (s)", ylabel="Δt (s)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=80)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default="brownian")
    parser.add_argument("--adhesion", default="force")
    parser.add_argument("--density", type=float, default=10000.0)
    parser.add_argument("--t-end", type=float, default=150.0)
    parser.add_argument("--n-free", type=int, default=24)
    parser.add_argument("--courant", type=float, default=0.15)
    parser.add_argument("--dt-max", type=float, default=1.0)
    parser.add_argument("--max-steps", type=int, default=10**6)
    parser.add_argument("--every", type=int, default=1)
    parser.add_argument("--advection", choices=("contact", "full"), default="contact",
                        help="full: every node with its full velocity (the code before the fix)")
    parser.add_argument("--out", default="brownian_top_density.npz")
    parser.add_argument("--figure", nargs="+", metavar=("OUT.png", "LABEL=RUN.npz"),
                        help="draw recorded runs instead of running")
    parser.add_argument("--quick", action="store_true", help="a smoke test: 8 elements to 1 s")
    args = parser.parse_args()
    if args.figure:
        if len(args.figure) < 2:
            parser.error("--figure needs OUT.png and at least one LABEL=RUN.npz")
        figure([item.split("=", 1) for item in args.figure[1:]], args.figure[0])
        return
    if args.quick:
        args.n_free, args.t_end = 8, 1.0
    run(args)


if __name__ == "__main__":
    main()
