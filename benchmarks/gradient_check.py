"""Trajectory gradients of a contact-area loss against central finite differences (issue 4, item 5).

    python benchmarks/gradient_check.py [--model discrete] [--n-free 12] [--dt 0.2] [--t-end 200]

Loss L = Σ_k w_k A_c(t_k) over 21 save times, w_k from 0.5 to 1.5; parameters u = ln(s0, t0,
σ_prot,max). A fixed time step (`--dt`; Courant and stability limits disabled) keeps the time grid
identical between the perturbed runs, so finite differences see only the parameters' effect.
Prints ∂L/∂u by reverse mode (`jax.grad`, checkpointed scan) and forward mode (`jax.jacfwd`),
central differences at steps 1e-3 … 1e-7, the relative errors, and XLA's peak-memory estimate
of each mode.
"""

import argparse
import json
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxspread import Config, Params, get_model, make_simulator  # noqa: E402

NAMES = ("s0", "t0", "sigma_prot_max")


def _peak_mib(f, x):
    m = jax.jit(f).lower(x).compile().memory_analysis()
    return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / 2**20


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="discrete")
    ap.add_argument("--n-free", type=int, default=12)
    ap.add_argument("--dt", type=float, default=0.2)
    ap.add_argument("--t-end", type=float, default=200.0)
    ap.add_argument("--density", type=float, default=1000.0)
    ap.add_argument("--bond-width", type=float, default=None, help="soft bond rule width (µm; discrete models)")
    args = ap.parse_args()
    config = Config(n_free=args.n_free, n_disk=args.n_free // 2, courant=1e6, stability=1e6,
                    dt_max=args.dt, max_steps=int(round(args.t_end / args.dt)) + 5)
    options = {} if args.bond_width is None else {"bond_width": args.bond_width}
    run = make_simulator(get_model(args.model, **options), config)
    t_save = jnp.linspace(0.0, args.t_end, 21)
    weights = jnp.linspace(0.5, 1.5, 21)

    def loss(u):
        params = Params(rho_l=args.density).replace(**{n: jnp.exp(u[i]) for i, n in enumerate(NAMES)})
        return jnp.sum(run(params, t_save).contact_area * weights)

    u0 = jnp.log(jnp.array([0.8, 66.0, 3529.0]))
    f = jax.jit(loss)
    out = {"model": args.model, "n_free": args.n_free, "dt": args.dt, "t_end": args.t_end,
           "bond_width": args.bond_width}
    t = time.perf_counter()
    out["loss"] = float(f(u0))
    out["forward_s"] = time.perf_counter() - t
    for name, g in (("reverse", jax.grad(loss)), ("forward", jax.jacfwd(loss))):
        t = time.perf_counter()
        out[name] = np.asarray(jax.jit(g)(u0)).tolist()
        out[f"{name}_s"] = time.perf_counter() - t
        out[f"{name}_peak_MiB"] = _peak_mib(g, u0)
    out["forward_peak_MiB_loss_only"] = _peak_mib(loss, u0)
    out["fd"] = {}
    for h in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        fd = np.array([(f(u0.at[i].add(h)) - f(u0.at[i].add(-h))) / (2 * h) for i in range(3)])
        out["fd"][str(h)] = fd.tolist()
        rel = np.abs(np.asarray(out["reverse"]) - fd) / np.abs(fd)
        print(f"h = {h:.0e}: FD {np.array2string(fd, precision=5)}  |rev − FD|/|FD| {np.array2string(rel, precision=2)}")
    print(f"reverse {np.array2string(np.asarray(out['reverse']), precision=6)}  "
          f"forward {np.array2string(np.asarray(out['forward']), precision=6)}")
    print(f"peak memory (MiB): loss {out['forward_peak_MiB_loss_only']:.1f}, reverse {out['reverse_peak_MiB']:.1f}, "
          f"forward {out['forward_peak_MiB']:.1f}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
