"""Audit of the protrusive zipper against the authors' MATLAB reference, one choice at a time.

Each variant switches one modelling choice of jaxspread's `protrusive` model (cortex + protrusion,
continuum contact, no adhesion) to what the reference computes (/work/shared/
REFERENCE_IMPLEMENTATION.md: §3.1 tension law, §3.2 Eq 11, §4.3 protrusion profile, §7.10 volume
band); the last one switches all of them. Each is run with `jaxspread.simulate` at the default
`Config()` and `Params()` (µ = 1660 Pa·s) to 100 s, saved every second; the table gives the
contact area A_c at 25, 50 and 100 s, its change relative to the baseline (jaxspread's choices),
the contact area when A_cell first reaches 1.26 and 1.39 A_cell,0 (the reference's runs: 98.16
and 119.82 µm²), the largest volume deviation and the number of steps. Two more variants use,
instead of the reference's table, the A_c at X = 1.26 that the baseline itself reaches (one
fixed-point pass): in the lower branch of Eq 11 only (the paper's definition of A_c,trans), and in
the reference's sharp law.

How the reference's choices enter without editing the library: `AuditParams` adds one field per
choice to `Params`, whose defaults are jaxspread's choices; `AuditProtrusion` reads the Eq 8 and
Eq 11 fields; inside `switched_in()` the tension law (Eq 1) and the volume seen by the volume
correction come from those fields through a wrapper of `timeloop._diagnostics`. The fields are
arrays, so all variants share one compilation. The full run also runs the library's own
`protrusive` model and reports how far the baseline is from it (it should be rounding error).

Usage::

    python benchmarks/reference_audit.py [--out audit.json] [--quick]

`--quick` (smoke check, under a minute): 8 + 4 elements, no library check.
"""

import argparse
import contextlib
import json
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxspread
from jaxspread.numerics import geometry as geo
from jaxspread.physics import laws, stresses
from jaxspread.simulation import timeloop

T_SAVE = np.arange(0.0, 101.0)  # s; the table reads 25, 50 and 100 s
T_TABLE = (25.0, 50.0, 100.0)
X_MARKS = (1.26, 1.39)  # A_cell/A_cell,0 at which the reference tabulates A_c (§3.3)
REFERENCE_TIP_OFFSET = 0.0025  # µm: the reference's last free node lies 0.05·D0 = 2.5 nm short (§4.3)
REFERENCE_TRANS_AREA = 98.15754  # µm²: its A_c,trans table value for N = 0 (§3.3)

EQ11_REFERENCE = {"eq11_sharp_switch": 1.0, "eq11_sharp_saturation": 1.0, "eq11_trans_fixed": 1.0,
                  "A_trans_ref": REFERENCE_TRANS_AREA}
TENSION_REFERENCE = {"tension_upper_slope": 0.54506, "tension_printed_blend": 1.0}
VARIANTS = (
    ("baseline", {}),
    ("protrusion peak 2.5 nm behind the contact line", {"tip_offset": REFERENCE_TIP_OFFSET}),
    ("tension upper slope 0.54506", {"tension_upper_slope": 0.54506}),
    ("tension law as coded (0.54506, printed blend)", TENSION_REFERENCE),
    ("Eq 11 middle branch: table A_c,trans", {"eq11_trans_fixed": 1.0, "A_trans_ref": REFERENCE_TRANS_AREA}),
    ("Eq 11 sharp switch at X = 1.26", {"eq11_sharp_switch": 1.0}),
    ("Eq 11 sharp saturation at A_c,trans + 120", {"eq11_sharp_saturation": 1.0}),
    ("Eq 11 as coded (sharp, table for both branches)", EQ11_REFERENCE),
    ("no volume correction within ±0.5 %", {"volume_tol": 0.005}),
    ("all reference choices", {"tip_offset": REFERENCE_TIP_OFFSET, **TENSION_REFERENCE, **EQ11_REFERENCE,
                               "volume_tol": 0.005}),
)


def self_consistent_variants(baseline):
    """Variants with the baseline's own A_c at X = 1.26 in place of the reference's table value."""
    area = baseline["contact_area_at_ratio_um2"]["1.26"]
    return (
        (f"Eq 11 lower branch: the run's own A_c,trans ({area:.2f})", {"A_trans_ref": area}),
        (f"Eq 11 as coded, with the run's own A_c,trans ({area:.2f})", {**EQ11_REFERENCE, "A_trans_ref": area}),
    )


class AuditParams(jaxspread.Params):
    """`Params` plus one field per audited choice; the defaults are jaxspread's choices.

    - `tip_offset` (µm): Eq 8 peaks this far behind the contact line (reference: 2.5 nm).
    - `tension_upper_slope` (mN/m): Eq 1's second slope (paper 0.545, reference 0.54506).
    - `tension_printed_blend`: 1 uses the reference's literal blend 0.7405x² − 0.0325x + 0.0225.
    - `eq11_trans_fixed`: 1 takes `A_trans_ref` as A_c,trans in the middle branch (not the latch).
    - `eq11_sharp_switch`: 1 switches Eq 11's branches at X = 1.26 (not a blend over 1.13–1.39).
    - `eq11_sharp_saturation`: 1 caps the middle branch at 1 (not a blend over ±20 µm²).
    - `volume_tol`: relative volume deviation left uncorrected (reference: 0.005).
    """

    tip_offset: float = 0.0
    tension_upper_slope: float = 0.545
    tension_printed_blend: float = 0.0
    eq11_trans_fixed: float = 0.0
    eq11_sharp_switch: float = 0.0
    eq11_sharp_saturation: float = 0.0
    volume_tol: float = 0.0


def audit_params(changes):
    """`AuditParams` with `changes`, every field an array (values are traced: one compilation)."""
    return jax.tree_util.tree_map(jnp.asarray, AuditParams(**changes))


def printed_tension(ratio, upper_slope):
    """Eq 1 as the reference codes it (§3.1): its printed quadratic on 1.13 ≤ X < 1.39 (mN/m)."""
    x = ratio - 1.0
    quadratic = 0.7405 * x * x - 0.0325 * x + 0.0225
    return jnp.where((ratio >= 1.13) & (ratio < 1.39), quadratic, laws.tension(ratio, upper_slope))


def audit_tension(ratio, params):
    """τ(X) in mN/m with the slope and blend that `params` selects."""
    derived = laws.tension(ratio, params.tension_upper_slope)
    printed = printed_tension(ratio, params.tension_upper_slope)
    return jnp.where(params.tension_printed_blend > 0, printed, derived)


def volume_seen(volume, params):
    """The volume the correction restores to V0: V0 + the part of V outside V0·(1 ± volume_tol).

    The library corrects by δ = (V0 − V_seen)/A_free; with this V_seen it moves V back to the edge
    of the band and leaves it alone inside, as the reference does (§7.10). `volume_tol` = 0 is V.
    """
    v0 = params.volume0
    inside = jnp.clip(volume, v0 * (1.0 - params.volume_tol), v0 * (1.0 + params.volume_tol))
    return v0 + (volume - inside)


def sharp_middle_branch(contact_area, area_trans, saturation_area):
    """Eq 11's middle branch capped at 1, without the saturation blend (§3.2, continuum runs)."""
    excess = jnp.maximum(contact_area - area_trans, 0.0)  # MATLAB would go complex below 0
    return jnp.minimum(0.35 + 0.65 * jnp.sqrt(excess / saturation_area), 1.0)


def audit_fraction(ratio, contact_area, area_trans, params):
    """Eq 11's P with the A_c,trans, switch and saturation that `params` selects.

    The library's branch values are `laws.protrusion_fraction` outside its blend window (X = 1:
    the lower branch, X = 2: the middle one with its saturation blend), joined by the same
    smoothstep in X, so the jaxspread settings give `laws.protrusion_fraction` itself.
    """
    a_trans = jnp.where(params.eq11_trans_fixed > 0, params.A_trans_ref, area_trans)
    options = {"lower_reference_area": params.A_trans_ref, "saturation_area": params.A_trans_dA}
    lower = laws.protrusion_fraction(1.0, contact_area, a_trans, **options)
    middle = jnp.where(params.eq11_sharp_saturation > 0,
                       sharp_middle_branch(contact_area, a_trans, params.A_trans_dA),
                       laws.protrusion_fraction(2.0, contact_area, a_trans, **options))
    weight = jnp.where(params.eq11_sharp_switch > 0, jnp.where(ratio >= 1.26, 1.0, 0.0),
                       laws.smoothstep((ratio - 1.13) / 0.26))
    return lower + weight * (middle - lower)


class AuditProtrusion(jaxspread.Protrusion):
    """`Protrusion` with the Eq 8 peak offset and the Eq 11 choices of `AuditParams`."""

    def traction(self, seg, r, z, params, frozen):
        nr, nz = geo.node_normals(seg, r, z)
        s = geo.arc_length(seg, r, z)
        return stresses.protrusion_stress(frozen.amplitude, s, s[-1] - params.tip_offset, params.s0, nr, nz)

    def amplitude(self, params, ratio, contact_area, area_trans):
        return params.sigma_prot_max * audit_fraction(ratio, contact_area, area_trans, params)


# The lower branch over `A_trans_ref` as given (the audited code's behaviour): row 8 sets it.
AUDIT_MODEL = jaxspread.Model("protrusive (audit)", (jaxspread.Cortex(), AuditProtrusion(lower_reference="fixed")),
                              jaxspread.ContinuumContact(), 1660.0)


@contextlib.contextmanager
def switched_in():
    """The time loop's diagnostics with the audited tension law and volume band (restored after)."""
    library = timeloop._diagnostics

    def diagnostics(seg, r, z, params):
        diag = dict(library(seg, r, z, params))
        diag["tension"] = audit_tension(diag["ratio"], params)
        diag["volume"] = volume_seen(diag["volume"], params)
        return diag

    timeloop._diagnostics = diagnostics
    try:
        yield
    finally:
        timeloop._diagnostics = library


def first_crossing(x, y, level):
    """y where x first reaches `level` (linear between samples), NaN if it never does."""
    above = np.flatnonzero(x >= level)
    if above.size == 0 or above[0] == 0:
        return float("nan")
    k = above[0]
    return float(np.interp(level, x[k - 1:k + 1], y[k - 1:k + 1]))


def summarize(traj, params, config):
    """The audited numbers of one trajectory (true volumes from the shapes, not `traj.volume`)."""
    seg = timeloop.Stepper(AUDIT_MODEL, config).seg
    volume = np.asarray(jax.vmap(lambda r, z: geo.volume_under(seg, r, z))(traj.r, traj.z))
    ratio = traj.cell_area / params.cell_area0
    return {
        "contact_area_um2": {f"{t:g}": float(np.interp(t, traj.t, traj.contact_area)) for t in T_TABLE},
        "contact_area_at_ratio_um2": {f"{x:g}": first_crossing(ratio, traj.contact_area, x) for x in X_MARKS},
        "max_volume_deviation": float(np.max(np.abs(volume / params.volume0 - 1.0))),
        "steps": int(traj.steps),
        "status": traj.message(),
    }


def run_variant(changes, config):
    params = audit_params(changes)
    start = time.perf_counter()
    with switched_in():
        traj = jaxspread.simulate(params, AUDIT_MODEL, T_SAVE, config)
    row = summarize(traj, params, config)
    row["wall_s"] = round(time.perf_counter() - start, 1)
    return row


def run_rows(variants, config):
    rows = []
    for name, changes in variants:
        print(f"{name} …", flush=True)
        rows.append({"variant": name, "changes": changes, **run_variant(changes, config)})
    return rows


def library_deviation(baseline, config):
    """Largest relative difference of A_c (25/50/100 s) between the baseline and the library's model."""
    traj = jaxspread.simulate(jaxspread.Params(), "protrusive", T_SAVE, config)
    ours = np.array(list(baseline["contact_area_um2"].values()))
    theirs = np.array([np.interp(t, traj.t, traj.contact_area) for t in T_TABLE])
    return float(np.max(np.abs(ours / theirs - 1.0)))


def relative_changes(row, baseline):
    return {t: row["contact_area_um2"][t] / a - 1.0 for t, a in baseline["contact_area_um2"].items()}


def markdown(rows):
    head = ("variant", "A_c 25 s", "50 s", "100 s", "Δ 25 s", "Δ 50 s", "Δ 100 s",
            "A_c(X=1.26)", "A_c(X=1.39)", "max |V/V0 − 1|", "steps")
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for row in rows:
        areas = row["contact_area_um2"].values()
        changes = row["relative_change"].values()
        marks = row["contact_area_at_ratio_um2"].values()
        lines.append("| " + " | ".join([row["variant"], *(f"{a:.2f}" for a in areas),
                                        *(f"{100 * c:+.3f} %" for c in changes), *(f"{m:.2f}" for m in marks),
                                        f"{row['max_volume_deviation']:.2e}", str(row["steps"])]) + " |")
    return "\n".join(lines)


def main(argv=None):
    jax.config.update("jax_enable_x64", True)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", metavar="PATH", help="also write the results as JSON")
    parser.add_argument("--quick", action="store_true", help="smoke check: 8 + 4 elements, no library check")
    args = parser.parse_args(argv)
    config = jaxspread.Config(n_free=8, n_disk=4) if args.quick else jaxspread.Config()

    start = time.perf_counter()
    rows = run_rows(VARIANTS, config)
    rows += run_rows(self_consistent_variants(rows[0]), config)
    for row in rows:
        row["relative_change"] = relative_changes(row, rows[0])
    deviation = None if args.quick else library_deviation(rows[0], config)
    wall = time.perf_counter() - start

    print()
    print(markdown(rows))
    if deviation is not None:
        print(f"\nbaseline vs the library's `protrusive` model: largest relative A_c difference {deviation:.1e}")
    print(f"wall time {wall:.0f} s; status: " + ", ".join(sorted({r['status'] for r in rows})))
    if args.out:
        result = {"config": {"n_free": config.n_free, "n_disk": config.n_disk}, "t_save_s": T_SAVE.tolist(),
                  "wall_s": round(wall, 1), "library_deviation": deviation, "variants": rows}
        with open(args.out, "w") as fh:
            json.dump(result, fh, indent=2, ensure_ascii=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
