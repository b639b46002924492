"""Effect of the receptor density ρ_R on the plateaus of the receptor-limited discrete model.

    python benchmarks/receptor_limit.py [--densities 3000,10000] [--receptors 500,1000,2000,4000]
                                        [--shifts 4] [--t-end 200] [--out receptor.json] [--quick]

The receptor-limited variant (`discrete-receptor`) spaces the ligand rings by the soft minimum
ρ_eff = (ρ_l^(−p) + ρ_R^(−p))^(−1/p) of ligand and receptor densities (the project's definition,
`laws.effective_site_density`; the paper's Appendix F is not in the text we have, and the
reference code's variant is disabled). For each ligand density it runs the plain discrete model
and the variant at each ρ_R (default Config, p = 4), averaged over `--shifts` lateral site shifts
(as the paper averages its discrete runs), and prints the contact area at 50, 100 s and t_end
(the plateau), ρ_eff, and the log-sensitivity d ln A(t_end)/d ln ρ_R between neighbouring ρ_R.
One `simulate` call per ligand density (one batch). `--quick`: 8 + 4 elements, 20 s, 2 shifts.
"""

import argparse
import json
import time

import jax
import numpy as np

from jaxspread import Config, Params, get_model, simulate, stack_params
from jaxspread.physics import laws


def plateaus(model, rho_l, receptors, shifts, t_save, config):
    """Shift-averaged contact areas (len(receptors) × len(t_save)) and the run's status text."""
    params = [Params(rho_l=rho_l, receptor_density=rho_r, site_shift=k / shifts)
              for rho_r in receptors for k in range(shifts)]
    traj = simulate(stack_params(params), model, t_save, config)
    area = np.asarray(traj.contact_area).reshape(len(receptors), shifts, -1).mean(axis=1)
    return area, traj.message()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", default="3000,10000")
    ap.add_argument("--receptors", default="500,1000,2000,4000")
    ap.add_argument("--shifts", type=int, default=4)
    ap.add_argument("--t-end", type=float, default=200.0)
    ap.add_argument("--out")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)

    config, t_end, shifts = Config(), args.t_end, args.shifts
    if args.quick:
        config, t_end, shifts = Config(n_free=8, n_disk=4), 20.0, 2
    t_save = np.array(sorted({min(50.0, t_end), min(100.0, t_end), t_end}))
    receptors = [float(x) for x in args.receptors.split(",")]
    rows = []
    print(f"| ρ_l (µm⁻²) | ρ_R (µm⁻²) | ρ_eff (µm⁻²) | " + " | ".join(f"A_c({t:g} s) (µm²)" for t in t_save)
          + " | d ln A/d ln ρ_R |")
    print("|" + "---|" * (4 + len(t_save)))
    for rho_l in (float(x) for x in args.densities.split(",")):
        start = time.perf_counter()
        plain, msg_plain = plateaus(get_model("discrete"), rho_l, [1.0], shifts, t_save, config)
        limited, msg = plateaus(get_model("discrete-receptor"), rho_l, receptors, shifts, t_save, config)
        wall = time.perf_counter() - start
        for i, rho_r in enumerate(receptors):
            rho_eff = float(laws.effective_site_density(rho_l, rho_r))
            slope = (np.log(limited[i + 1, -1] / limited[i, -1]) / np.log(receptors[i + 1] / rho_r)
                     if i + 1 < len(receptors) else float("nan"))
            rows.append({"rho_l": rho_l, "rho_R": rho_r, "rho_eff": rho_eff,
                         "area": limited[i].tolist(), "dlnA_dlnrhoR": slope})
            print(f"| {rho_l:g} | {rho_r:g} | {rho_eff:.0f} | " + " | ".join(f"{a:.1f}" for a in limited[i])
                  + f" | {slope:.3f} |")
        rows.append({"rho_l": rho_l, "rho_R": None, "rho_eff": rho_l, "area": plain[0].tolist(),
                     "wall_s": wall, "status": [msg_plain, msg]})
        print(f"| {rho_l:g} | — (plain discrete) | {rho_l:g} | " + " | ".join(f"{a:.1f}" for a in plain[0])
              + f" | — |   ({wall:.0f} s; {msg})")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"t_save": t_save.tolist(), "shifts": shifts, "quick": args.quick, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
