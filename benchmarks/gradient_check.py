"""Trajectory gradients of a contact-area loss against central finite differences.

    python benchmarks/gradient_check.py [--model discrete] [--n-free 12] [--dt 0.2] [--t-end 200]
                                        [--quick]

Loss L = Σ_k w_k A_c(t_k) over 21 save times, w_k from 0.5 to 1.5; parameters u = ln(s0, t0,
σ_prot,max). A fixed time step (`--dt`; Courant and stability limits disabled) keeps the time grid
identical between the perturbed runs, so finite differences see only the parameters' effect.
Prints ∂L/∂u by reverse mode (`jax.grad`, checkpointed scan) and forward mode (`jax.jacfwd`),
central differences at steps 1e-3 … 1e-7, the relative errors, and XLA's peak-memory estimate
of each mode. `--quick` (smoke test): 8 elements, 5 s.
"""

import argparse
import json
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxspread import Config, Params, SemiImplicit, get_model, make_simulator

NAMES = ("s0", "t0", "sigma_prot_max")


def _compiled(f, x):
    """`jax.jit(f)` compiled for `x`, its value at `x` and the wall time of both (s)."""
    t = time.perf_counter()
    compiled = jax.jit(f).lower(x).compile()
    value = jax.block_until_ready(compiled(x))
    return compiled, value, time.perf_counter() - t


def _peak_mib(compiled):
    m = compiled.memory_analysis()
    return (m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes) / 2**20


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="discrete")
    ap.add_argument("--n-free", type=int, help="free-surface elements; 12, quick 8")
    ap.add_argument("--dt", type=float, default=0.2)
    ap.add_argument("--t-end", type=float, help="end time (s); 200, quick 5")
    ap.add_argument("--density", type=float, default=1000.0)
    ap.add_argument("--bond-width", type=float, default=None, help="soft bond rule width (µm; discrete models)")
    ap.add_argument("--quick", action="store_true", help="smoke run: 8 elements, 5 s")
    args = ap.parse_args()
    args.n_free = args.n_free or (8 if args.quick else 12)
    args.t_end = args.t_end or (5.0 if args.quick else 200.0)
    config = Config(n_free=args.n_free, n_disk=args.n_free // 2, step=SemiImplicit(courant=1e6),
                    contact_advance=1e6,
                    dt_max=args.dt, max_steps=int(round(args.t_end / args.dt)) + 5)
    options = {} if args.bond_width is None else {"bond_width": args.bond_width}
    run = make_simulator(get_model(args.model, **options), config)
    t_save = jnp.linspace(0.0, args.t_end, 21)
    weights = jnp.linspace(0.5, 1.5, 21)

    def loss(u):
        params = Params(rho_l=args.density).replace(**{n: jnp.exp(u[i]) for i, n in enumerate(NAMES)})
        return jnp.sum(run(params, t_save).contact_area * weights)

    u0 = jnp.log(jnp.array([0.8, 66.0, 3529.0]))
    out = {"model": args.model, "n_free": args.n_free, "dt": args.dt, "t_end": args.t_end,
           "bond_width": args.bond_width}
    f, value, out["forward_s"] = _compiled(loss, u0)
    out["loss"] = float(value)
    out["forward_peak_MiB_loss_only"] = _peak_mib(f)
    for name, g in (("reverse", jax.grad(loss)), ("forward", jax.jacfwd(loss))):
        compiled, value, out[f"{name}_s"] = _compiled(g, u0)
        out[name] = np.asarray(value).tolist()
        out[f"{name}_peak_MiB"] = _peak_mib(compiled)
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
