"""Constitutive laws: tension (Eq 1), protrusion strength (Eqs 11, 13), bond threshold (Eq 12).

Every function here is pure jnp: no Python branching on values, branches selected with `jnp.where`
and, where a discarded branch could produce NaN (a square root or a division), its inputs are
sanitised first (the "double-where" idiom), so values and gradients stay finite for any input.
Units follow the interface convention: areas in µm², tension in mN/m, lengths in µm, time in s.
"""

import jax
import jax.numpy as jnp

# Eq 1 knots and slopes (area ratio X = A_cell/A_cell,0; tension in mN/m).
_TENSION_REST = 0.01
_TENSION_LOWER_SLOPE = 0.16
_TENSION_PAPER_UPPER_SLOPE = 0.545
_X_TRANS = 1.26
_X_BLEND_LO = 1.13
_X_BLEND_HI = 1.39

# Eq 11 constants.
LATCH_WIDTH = 0.005  # width in X of the latch of A_c,trans (`latch_transition_area`)
_P_LOW_0 = 0.05
_P_LOW_1 = 0.3
_P_MID_0 = 0.35  # = _P_LOW_0 + _P_LOW_1: the two branches meet at A_c = A_c,trans
_P_MID_1 = 0.65


def _safe_sqrt(x):
    """√max(x, 0) whose gradient is 0 (not NaN) for x ≤ 0."""
    positive = x > 0.0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def tension(area_ratio, upper_slope=_TENSION_PAPER_UPPER_SLOPE):
    """Cortical tension τ(X) in mN/m: Eq 1 with its C¹ quadratic blend over 1.13 ≤ X < 1.39.

    With X = A_cell/A_cell,0 and x = X − 1 (docs/model.md §3, "Cortical tension"):
    - X < 1.13: τ = 0.01 + 0.16x;
    - 1.13 ≤ X < 1.39: the quadratic that matches value and slope of both lines at both knots,
      τ = 0.0308 + 0.16(X − 1.13) + c(X − 1.13)², c = (s − 0.16)/(2·0.26);
    - X ≥ 1.39: τ = 0.0516 + s(X − 1.26), s = `upper_slope`.

    The paper (and docs/model.md §3) give s = 0.545; the reference code uses 0.54506, and the printed
    blend 0.7405x² − 0.0325x + 0.0225 is that code's quadratic rounded to four digits. Such a
    quadratic exists exactly because both lines pass through (1.26, 0.0516), the midpoint of the
    window; the coefficients are derived here rather than copied so that the blend is C¹ to
    rounding error (the printed ones leave a value jump of 1.06e-5 mN/m at X = 1.13 and slope
    jumps of 3e-5 to 9e-5). For s = 0.545 they are 0.740385x² − 0.0325x + 0.0225125, within
    1.06e-5 mN/m of the printed blend on the whole window (the same bound holds for s = 0.54506,
    which reproduces the reference).

    **Arguments:**
    - `area_ratio`: X = A_cell/A_cell,0 (dimensionless), any shape.
    - `upper_slope`: slope of the high-tension branch (mN/m per unit X).

    **Returns:** τ in mN/m, the shape of `area_ratio`.
    """
    x = jnp.asarray(area_ratio)
    lower = _TENSION_REST + _TENSION_LOWER_SLOPE * (x - 1.0)
    knot_value = _TENSION_REST + _TENSION_LOWER_SLOPE * (_X_BLEND_LO - 1.0)  # 0.0308
    trans_value = _TENSION_REST + _TENSION_LOWER_SLOPE * (_X_TRANS - 1.0)  # 0.0516
    upper = trans_value + upper_slope * (x - _X_TRANS)
    u = x - _X_BLEND_LO
    curvature = (upper_slope - _TENSION_LOWER_SLOPE) / (2.0 * (_X_BLEND_HI - _X_BLEND_LO))
    blend = knot_value + _TENSION_LOWER_SLOPE * u + curvature * u * u
    return jnp.where(x < _X_BLEND_LO, lower, jnp.where(x < _X_BLEND_HI, blend, upper))


def smoothstep(x):
    """C¹ cubic step: 3x² − 2x³ on [0, 1], 0 below, 1 above.

    Compact support: the step is exactly 0 and 1 outside [0, 1], unlike a sigmoid, whose
    exponential tails leave every input partly switched. Eq 11's blend in X is then exactly the
    lower branch below X = 1.13 and exactly the middle branch above 1.39, and the soft bond rule
    (`contact.bond_step`) forms no bond at all farther than half a width above the threshold (a
    sigmoid's tail lets a stalled contact line creep ring by ring at a rate ∝ e^(−Δh/w)).
    """
    x = jnp.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _middle_branch(excess_area, saturation_area, blend_half_width):
    """Eq 11's middle branch 0.35 + 0.65·(ΔA/120)^½, joined C¹ to 1 by a cubic over 120 ± 20 µm²."""
    root = _safe_sqrt(excess_area / saturation_area)
    sqrt_branch = _P_MID_0 + _P_MID_1 * root
    start = saturation_area - blend_half_width
    start_value = _P_MID_0 + _P_MID_1 * jnp.sqrt(start / saturation_area)
    start_slope = 0.5 * _P_MID_1 / jnp.sqrt(start * saturation_area)  # dP/dA_c in µm⁻²
    span = 2.0 * blend_half_width
    t = jnp.clip((excess_area - start) / span, 0.0, 1.0)
    # Hermite basis; the end value is 1 with zero slope.
    h00 = (1.0 + 2.0 * t) * (1.0 - t) ** 2
    h10 = t * (1.0 - t) ** 2
    h01 = smoothstep(t)
    hermite = h00 * start_value + h10 * span * start_slope + h01
    return jnp.where(
        excess_area < start, sqrt_branch, jnp.where(excess_area < start + span, hermite, 1.0)
    )


def protrusion_fraction(
    area_ratio,
    contact_area,
    contact_area_trans,
    lower_reference_area=None,
    saturation_area=120.0,
    blend_half_width=20.0,
):
    """Protrusion strength P = σ_prot/σ_prot,max ∈ [0.05, 1], the paper's Eq 11 smoothed to C¹.

    Branches of Eq 11 (A_c, A_c,trans in µm², X = A_cell/A_cell,0):
    - lower, P_lo = 0.05 + 0.3·A_c/A_ref (capped at 1), A_ref = `lower_reference_area` if given,
      else A_c,trans;
    - middle, P_mid = 0.35 + 0.65·((A_c − A_c,trans)/120)^½, taken as 0.35 for A_c < A_c,trans, and
      joined to 1 by a cubic Hermite (value and slope of the square root at A_c,trans + 100, value 1
      and slope 0 at + 140): P_mid = 1 above A_c,trans + 140;
    - the switch at X = 1.26 becomes a C¹ blend in X over 1.13 ≤ X ≤ 1.39:
      P = P_lo + w(X)(P_mid − P_lo), w = 3t² − 2t³, t = (X − 1.13)/0.26 clipped to [0, 1].

    This is the "Hermite blend in X between the two branch values" construction: it needs no
    cached state (unlike the reference's zone-2 cubic in A_c, REFERENCE §3.2, whose end points are
    contact areas remembered from the trajectory), is defined for any inputs, equals the lower
    branch exactly for X ≤ 1.13 and the middle branch (with its saturation) exactly for X ≥ 1.39,
    is non-decreasing in A_c, and is C¹ in X and A_c everywhere except at A_c = A_c,trans, where
    Eq 11's square root itself has an infinite slope from above (the gradient there is finite:
    the one-sided value from below). For X < 1.39 and A_c > A_c,trans + 140 (not reached by a
    spreading cell) P is the blend, below 1.

    `lower_reference_area` exists because a causal simulator cannot know A_c,trans before X reaches
    1.26: with the latched value (`latch_transition_area`), which equals A_c until then, the lower
    branch would be the constant 0.35. The reference uses a fixed area there (98.16 µm², its
    N = 0 table value; `Params.A_trans_ref`).

    **Arguments:**
    - `area_ratio`: X = A_cell/A_cell,0.
    - `contact_area`: A_c (µm²).
    - `contact_area_trans`: A_c,trans (µm²), the latched contact area at X = 1.26.
    - `lower_reference_area`: area (µm²) dividing A_c in the lower branch; default A_c,trans.
    - `saturation_area`: the 120 µm² of Eq 11 (`Params.A_trans_dA`).
    - `blend_half_width`: half-width (µm²) of the saturation blend (20: the reference's 100…140).

    **Returns:** P (dimensionless), the broadcast shape of the inputs.
    """
    x = jnp.asarray(area_ratio)
    a_c = jnp.asarray(contact_area)
    a_trans = jnp.asarray(contact_area_trans)
    a_ref = a_trans if lower_reference_area is None else jnp.asarray(lower_reference_area)
    a_ref = jnp.maximum(a_ref, 1e-12)  # a zero reference area (no contact yet) must not give inf
    lower = jnp.minimum(_P_LOW_0 + _P_LOW_1 * a_c / a_ref, 1.0)
    middle = _middle_branch(a_c - a_trans, saturation_area, blend_half_width)
    weight = smoothstep((x - _X_BLEND_LO) / (_X_BLEND_HI - _X_BLEND_LO))
    return lower + weight * (middle - lower)


def protrusion_fraction_sharp(area_ratio, contact_area, contact_area_trans, saturation_area=120.0):
    """Eq 11 unsmoothed, as the reference code's continuum runs evaluate it (REFERENCE §3.2).

    P = 0.05 + 0.3·A_c/A_c,trans for X < 1.26, else min(0.35 + 0.65·((A_c − A_c,trans)/120)^½, 1),
    the square root taken as 0 below A_c,trans (where the reference goes complex), P ≤ 1. The
    reference passes its table value of A_c,trans (98.15754 µm² at N = 0) to both branches. It
    jumps at X = 1.26 unless A_c equals that value there: for reproducing the authors' figures
    (docs/reference_audit.md row 7), not for gradients.
    """
    x = jnp.asarray(area_ratio)
    a_c = jnp.asarray(contact_area)
    a_trans = jnp.maximum(jnp.asarray(contact_area_trans), 1e-12)
    lower = jnp.minimum(_P_LOW_0 + _P_LOW_1 * a_c / a_trans, 1.0)
    middle = jnp.minimum(_P_MID_0 + _P_MID_1 * _safe_sqrt((a_c - a_trans) / saturation_area), 1.0)
    return jnp.where(x < _X_TRANS, lower, middle)


def latch_transition_area(
    contact_area_trans_old, contact_area, area_ratio, contact_area_old, width=LATCH_WIDTH
):
    """Advance the smooth latch for A_c,trans (Eq 11) by one time step; the new value in µm².

    A_c,trans is the contact area when A_cell first reaches 1.26·A_cell,0. As a state variable it
    accumulates the contact-area increments weighted by an open switch,
        A_c,trans ← A_c,trans + (1 − s(X))·(A_c − A_c,old),   s(X) = sigmoid((X − 1.26)/width),
    so it tracks A_c while X < 1.26 and freezes once X is a few widths above. The increment form is
    used instead of a relaxation A ← s·A_old + (1 − s)·A_c (docs/model.md §4's wording) because the
    relaxation keeps creeping toward A_c while 1 − s is small but non-zero, by an amount that
    depends on the number of steps (finer steps freeze later, by ~width·ln(steps per width) in X).
    The increment form is a Stieltjes sum ∫(1 − s) dA_c: independent of the step size, and exact
    for locally linear A_c(X) by the symmetry of the sigmoid.

    Use in a time loop: initialise A_c,trans = A_c(0); after each step call this with the new
    contact area, the previous one and the step's area ratio (the mean of X before and after the
    step is second-order accurate; X after the step is first-order). If X later falls back below
    1.26 the latch reopens and accumulates again.

    **Arguments:**
    - `contact_area_trans_old`: the latched value before the step (µm²).
    - `contact_area`: A_c after the step (µm²).
    - `area_ratio`: X = A_cell/A_cell,0 during the step.
    - `contact_area_old`: A_c before the step (µm²).
    - `width`: switch width in X (default 0.005).

    **Returns:** the latched A_c,trans after the step (µm²).
    """
    switch = jax.nn.sigmoid((jnp.asarray(area_ratio) - _X_TRANS) / width)
    return contact_area_trans_old + (1.0 - switch) * (contact_area - contact_area_old)


def latch_closed(area_ratio, width=LATCH_WIDTH):
    """Whether the latch of A_c,trans has frozen: X above 1.26 by ten widths (1 − s < 5e-5)."""
    return jnp.asarray(area_ratio) > _X_TRANS + 10.0 * width


def protrusion_activity(activity, new_bonds, dt, t0):
    """Advance the per-site protrusion clocks of Eq 13 by one step; the applied activity is their max.

    Each bond site k keeps a clock a_k ← a_k·e^(−Δt/t0) + ΔB_k, where ΔB_k ≥ 0 is the step's
    increase of its (soft) bond weight. A site that bonds at t_k (its weight rising from 0 to 1,
    in one step or several) then has a_k = e^(−(t − t_k)/t0), to O(Δt/t0), and the applied
    activity max_k a_k = e^(−(t − t_bind)/t0) with t_bind the latest bond: σ̃_prot = σ_prot·max_k a_k
    (Eq 13). The max of continuous clocks is continuous in the bond weights, so a soft bond's time
    moves the protrusion continuously. (A single clock reset by the contact-line advance would
    re-arm the protrusion on a soft bond's first fraction of a nanometre, and a stalled contact
    line would creep on by positive feedback; one reset by the relative bond increase would jump
    when a bond completes. For sharp bonds all three agree.)

    **Arguments:**
    - `activity`: the clocks a_k before the step (any shape, one per site).
    - `new_bonds`: ΔB_k over the step (negative values count as 0).
    - `dt`: time step (s); `t0`: decay time (s, Eq 13).

    **Returns:** the clocks after the step (shape of `activity`); take `jnp.max` for the activity.
    """
    return activity * jnp.exp(-dt / t0) + jnp.maximum(new_bonds, 0.0)


def _log1p_over_x(y):
    """ln(1 + y)/y, with its series near y = 0 (double-where)."""
    small = jnp.abs(y) < 1e-4
    y_safe = jnp.where(small, 1.0, y)
    series = 1.0 - y / 2.0 + y * y / 3.0 - y * y * y / 4.0
    return jnp.where(small, series, jnp.log1p(y_safe) / y_safe)


def bond_threshold(tension_mN_per_m, cell_area_um2, kBT=4.11e-21, kappa_b=1e-18):
    """Bond-formation distance d_thresh in µm: the rms membrane fluctuation height of Eq 12.

    d_thresh = sqrt(k_BT/(4πτ)·ln(1 + τA_cell/(π²κ_b))), evaluated in SI (τ: mN/m = 1e-3 N/m,
    A_cell: µm² = 1e-12 m², energies in J) and returned in µm. It is finite as τ → 0
    (→ sqrt(k_BT·A_cell/(4π³κ_b))). Defaults give 13.3 nm at rest (τ = 0.01 mN/m, A = 226.98 µm²),
    6.8 nm at τ = 0.0516 and 2.6 nm at τ = 0.5 mN/m (docs/model.md §5).

    **Arguments:**
    - `tension_mN_per_m`: cortical tension τ (mN/m), τ > −π²κ_b/A_cell.
    - `cell_area_um2`: cell surface area A_cell (µm²).
    - `kBT`: thermal energy (J); `kappa_b`: bending modulus (J).

    **Returns:** d_thresh (µm).
    """
    tau = jnp.asarray(tension_mN_per_m) * 1e-3
    area = jnp.asarray(cell_area_um2) * 1e-12
    ratio = area / (jnp.pi**2 * kappa_b)  # 1/τ scale, m/N
    mean_square = kBT / (4.0 * jnp.pi) * ratio * _log1p_over_x(tau * ratio)  # m²
    return jnp.sqrt(mean_square) * 1e6


def effective_site_density(rho_ligand, rho_receptor, sharpness=4.0):
    """Bondable site density (µm⁻²), receptor-limited variant: a smooth minimum of the densities.

    The project's definition (the reference's code for this variant is disabled, REFERENCE §5.5;
    paper Fig 8B dashed): the p-norm soft minimum
        ρ_eff = (ρ_l^(−p) + ρ_R^(−p))^(−1/p) = min·(1 + (min/max)^p)^(−1/p),
    which is ≤ min(ρ_l, ρ_R), tends to the smaller density when they differ by much, equals
    2^(−1/p)·ρ at ρ_l = ρ_R (0.84ρ for p = 4) and tends to the hard minimum as p → ∞. It is 0 when
    either density is 0, with finite gradients there.

    **Arguments:**
    - `rho_ligand`: ligand density ρ_l (µm⁻², ≥ 0).
    - `rho_receptor`: receptor density ρ_R (µm⁻², ≥ 0).
    - `sharpness`: p ≥ 1 (`Params.receptor_sharpness`).

    **Returns:** ρ_eff (µm⁻²).
    """
    rho_l = jnp.asarray(rho_ligand)
    rho_r = jnp.asarray(rho_receptor)
    lo = jnp.minimum(rho_l, rho_r)
    hi = jnp.maximum(rho_l, rho_r)
    ratio = lo / jnp.where(hi > 0.0, hi, 1.0)
    # ratio**p has a NaN p-derivative at ratio = 0 (0·log 0): sanitise it.
    nonzero = ratio > 0.0
    ratio_p = jnp.where(nonzero, jnp.where(nonzero, ratio, 1.0) ** sharpness, 0.0)
    return lo * (1.0 + ratio_p) ** (-1.0 / sharpness)
