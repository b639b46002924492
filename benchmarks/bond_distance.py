"""The discrete model's bond distance: height over the ring vs Euclidean closest distance (issue 16.3).

For each ligand density (default 1000 and 10⁴ µm⁻²) it runs the discrete model (default
`Params`, site shift 0, default `Config`) to `--t-end` (15 s) twice, with the bond distance of
`DiscreteContact` set to "height" (the earlier rule: height of the membrane over the ring) and to
"euclidean" (the default: closest distance of the membrane, the membrane within d_thresh of the
contact point left out), and prints

- the contact area at the end with each rule and their relative change;
- on the Euclidean run's saved shapes (every `--every` s), for the candidate rings (those the
  membrane passes over, 0.1 nm or more outside the contact line) within 3·d_thresh: the range of the ratio
  height / closest distance (no exclusion) and height / the rule's distance (with it: larger
  than the closest distance only for rings within ~d_thresh of the contact line), and for the
  next ring ahead its height, both distances and d_thresh (nm) at the first snapshots, and in
  how many snapshots it is already within d_thresh by the height and by the rule's distance.

Usage: `python benchmarks/bond_distance.py [--quick] [--t-end 15] [--every 0.5]
[--densities 1000,10000] [--json out.json]`. `--quick`: a 2 s run at 1000 µm⁻² on 12 + 6 elements.
"""

import argparse
import json
import time

import jax
import numpy as np


def run(rho, distance, t_save, config):
    import equinox as eqx

    import jaxspread
    from jaxspread.physics.contact import DiscreteContact

    base = jaxspread.get_model("discrete")
    model = eqx.tree_at(lambda m: m.contact, base, DiscreteContact(bond_width=base.contact.bond_width,
                                                                 max_density=base.contact.max_density,
                                                                 distance=distance))
    params = jaxspread.Params(rho_l=rho)
    start = time.perf_counter()
    traj = jaxspread.simulate(params, model, t_save, config)
    return model, params, traj, time.perf_counter() - start


def ring_distances(model, params, traj, config, reach=0.3):
    """Per snapshot: (t, d_thresh, [(ring offset, height, rule's distance, closest distance without
    the exclusion)] of the candidate rings), in µm."""
    import jax.numpy as jnp

    from jaxspread.physics import laws
    from jaxspread.physics.contact import closest_distance
    from jaxspread.simulation.timeloop import Stepper

    seg = Stepper(model, config).seg
    rule = model.contact
    all_radii = np.asarray(rule.radii(params))

    @jax.jit
    def measure(r, z, radii, d_thresh):
        dist, reached, height, _, coeffs = rule.distances(seg, r, z, radii, d_thresh)
        return dist, reached, height, closest_distance(seg, coeffs, radii, 1e-7)  # no exclusion

    out = []
    for k in range(1, len(traj.t)):
        r, z = np.asarray(traj.r[k]), np.asarray(traj.z[k])
        if not np.isfinite(r).all():
            continue
        d_thresh = float(laws.bond_threshold(traj.tension[k], traj.cell_area[k], params.kBT, params.kappa_b))
        ahead = all_radii[(all_radii > r[-1]) & (all_radii <= r[-1] + reach)]
        padded = np.full(int(np.ceil(reach * np.sqrt(rule.max_density))) + 2, ahead[-1] if ahead.size else r[-1])
        padded[:ahead.size] = ahead
        dist, reached, height, free = (np.asarray(a)[:ahead.size] for a in measure(
            jnp.asarray(r), jnp.asarray(z), jnp.asarray(padded), d_thresh))
        rings = [(a - r[-1], h, d, f) for a, h, d, f, ok in zip(ahead, height, dist, free, reached) if ok]
        out.append((float(traj.t[k]), d_thresh, rings))
    return out


def summarize(snapshots):
    ratios, rule_ratios, next_rows, within_h, within_d = [], [], [], 0, 0
    for t, d_thresh, rings in snapshots:
        # Rings less than 0.1 nm ahead of the contact line (both measures ~0) are left out of the ratios.
        ratios.extend(h / f for off, h, d, f in rings if off > 1e-4 and f < 3 * d_thresh)
        rule_ratios.extend(h / d for off, h, d, f in rings if off > 1e-4 and d < 3 * d_thresh)
        if rings:
            off, h, d, f = rings[0]
            next_rows.append((t, off * 1e3, h * 1e3, f * 1e3, d * 1e3, d_thresh * 1e3))
            within_h += h < d_thresh
            within_d += d < d_thresh

    def stats(x):
        return [float(np.min(x)), float(np.median(x)), float(np.max(x))] if x else None

    return {
        "ratio": stats(ratios),  # height / closest distance: min, median, max
        "rule_ratio": stats(rule_ratios),  # height / the rule's distance (with the exclusion)
        "candidates": len(ratios),
        "next_ring_nm": next_rows,  # (t s, offset, height, closest distance, rule's distance, d_thresh)
        "next_within_by_height": int(within_h),
        "next_within_by_distance": int(within_d),
        "snapshots": len(next_rows),
    }


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    from jaxspread import Config

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--t-end", type=float, default=15.0)
    ap.add_argument("--every", type=float, default=0.5)
    ap.add_argument("--densities", default="1000,10000")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    config = Config()
    densities = [float(x) for x in args.densities.split(",")]
    t_end = args.t_end
    if args.quick:
        config, densities, t_end = Config(n_free=12, n_disk=6), [1000.0], 2.0
    t_save = np.arange(0.0, t_end + 1e-9, args.every)

    results = {}
    for rho in densities:
        row = {}
        for distance in ("height", "euclidean"):
            model, params, traj, seconds = run(rho, distance, t_save, config)
            row[distance] = {"area": float(traj.contact_area[-1]), "steps": int(traj.steps),
                             "status": traj.message(), "seconds": seconds}
            if distance == "euclidean":
                row["distances"] = summarize(ring_distances(model, params, traj, config))
        row["area_change"] = row["euclidean"]["area"] / row["height"]["area"] - 1.0
        results[rho] = row
        s = row["distances"]
        print(f"ρ_l = {rho:g} µm⁻², A_c({t_end:g} s): height rule {row['height']['area']:.3f} µm², "
              f"Euclidean {row['euclidean']['area']:.3f} µm² ({100 * row['area_change']:+.2f} %); steps "
              f"{row['height']['steps']} / {row['euclidean']['steps']}; {row['euclidean']['status']}")
        if s["ratio"] is not None:
            print(f"  height / closest distance over {s['candidates']} candidate rings (distance < 3 d_thresh): "
                  "{:.3f} – {:.3f} (median {:.3f})".format(*[s["ratio"][i] for i in (0, 2, 1)]))
            print("  height / the rule's distance (membrane within d_thresh of the contact point left out): "
                  "{:.3f} – {:.3f} (median {:.3f})".format(*[s["rule_ratio"][i] for i in (0, 2, 1)]))
        print(f"  next ring within d_thresh in {s['next_within_by_height']} (height) / "
              f"{s['next_within_by_distance']} (distance) of {s['snapshots']} snapshots")
        print("  first snapshots, next ring (nm): t, offset, height, closest distance, rule's distance, d_thresh")
        for t, off, h, f, d, dt in s["next_ring_nm"][:8]:
            print(f"    {t:5.1f} s  {off:6.2f}  {h:6.2f}  {f:6.2f}  {d:6.2f}  {dt:6.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({str(k): v for k, v in results.items()}, f, indent=1)


if __name__ == "__main__":
    main()
