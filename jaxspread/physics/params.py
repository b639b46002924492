"""Physical parameters (docs/model.md §8): defaults, validation and `--set name=value` parsing.

`Params` is an immutable `equinox.Module`: a pytree whose leaves are the parameter values, so it
passes through `jit`, `vmap` (fields holding arrays of a common batch shape) and `grad`. Units are
the interface units µm, s, Pa, mN/m, molecules/µm² and J. The laws that are fixed by the paper
(Eq 1's knots and slopes, Eq 11's 0.05/0.3/0.65 and 1.26) are constants of `jaxspread.physics.laws`, not
fields.
"""

import dataclasses
import math
from typing import NamedTuple

import equinox as eqx
import numpy as np


class Params(eqx.Module):
    """Every physical parameter of the model, with its default (docs/model.md §8; paper equation numbers).

    **Fields** (interface units):
    - `d0`: resting cell diameter (µm), 8.5. A_cell,0 = πd0², V0 = πd0³/6.
    - `mu`: cytoplasmic viscosity (Pa·s), Eqs 2–4: 1660 (protrusive zipper; 200 for the Brownian
      zipper).
    - `s0`: decay length of the protrusion stress along the free surface (µm), Eq 8: 0.8.
    - `sigma_prot_max`: maximal protrusion stress (Pa), Eq 11: 3529 (the reference's value of the
      paper's 3.5 kPa).
    - `t0`: decay time of the protrusion after the latest new bond (s), Eq 13: 66.
    - `sigma_o`: adhesion stress scale (Pa), Eq 6: 368.5.
    - `D0`: range of the adhesion potential, and the distance of the ligand plane below the
      contact plane (µm), Eq 6: 0.05.
    - `rho_l`: ligand density (µm⁻²), Eqs 6 and 12 (site spacing ρ_l^(−1/2)): 1000.
    - `kBT`: thermal energy (J), Eq 12: 4.11e-21.
    - `kappa_b`: membrane bending modulus (J), Eq 12: 1e-18.
    - `receptor_density`: receptor density of the receptor-limited variant (µm⁻²), Fig 8B: 1000.
    - `receptor_sharpness`: exponent p of the soft minimum of ligand and receptor densities in that
      variant (`laws.effective_site_density`), ≥ 1: 4.
    - `A_trans_dA`: the 120 µm² of Eq 11: contact-area excess over A_c,trans at which the protrusion
      saturates (µm²), > 20 (its C¹ blend spans ±20 µm²).
    - `A_trans_ref`: the area dividing A_c in Eq 11's lower branch (µm²), 98.1575 (the reference's
      N = 0 table value). A_c,trans is only known once X reaches 1.26; by default
      (`Protrusion(lower_reference="consistent")`) this is the guess from which a first pass finds
      the run's own A_c,trans (the result hardly depends on it); with `"fixed"` it is used as given.
    - `contact_radius0`: initial contact radius of the resting sphere (µm), 0.1276 (the reference's
      start, A_c = 0.0511 µm²).
    - `site_shift`: lateral shift of the discrete ligand rings as a fraction of their spacing,
      in [0, 1): 0. The paper averages discrete runs over such shifts (a `vmap` over this field).
    """

    d0: float = 8.5
    mu: float = 1660.0
    s0: float = 0.8
    sigma_prot_max: float = 3529.0
    t0: float = 66.0
    sigma_o: float = 368.5
    D0: float = 0.05
    rho_l: float = 1000.0
    kBT: float = 4.11e-21
    kappa_b: float = 1e-18
    receptor_density: float = 1000.0
    receptor_sharpness: float = 4.0
    A_trans_dA: float = 120.0
    A_trans_ref: float = 98.1575
    contact_radius0: float = 0.1276
    site_shift: float = 0.0

    @property
    def cell_area0(self):
        """Resting cell area A_cell,0 = πd0² (µm²), 226.98 for the default d0."""
        return math.pi * self.d0**2

    @property
    def volume0(self):
        """Resting cell volume V0 = πd0³/6 (µm³), 321.56 for the default d0."""
        return math.pi * self.d0**3 / 6.0

    def replace(self, **changes):
        """A copy with the given fields changed; unknown names raise `ValueError` listing valid ones."""
        unknown = sorted(set(changes) - set(names()))
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {', '.join(unknown)}; valid names: {', '.join(names())}"
            )
        return dataclasses.replace(self, **changes)


def names():
    """The field names of `Params`, in declaration order."""
    return tuple(f.name for f in dataclasses.fields(Params))


class FieldInfo(NamedTuple):
    """What a `Params` field means, its unit and its allowed range (values must also be finite)."""

    meaning: str  # one line, with the paper's equation
    unit: str  # interface unit; "" when dimensionless
    lower: float
    lower_inclusive: bool
    upper: float  # inclusive

    def allowed(self, with_unit=True):
        """The allowed range as text, e.g. `(0, ∞) µm` or `[0, 1]`."""
        return _describe_range(self.lower, self.lower_inclusive, self.upper, self.unit if with_unit else "")


FIELDS = {
    "d0": FieldInfo("resting cell diameter", "µm", 0.0, False, math.inf),
    "mu": FieldInfo("cytoplasmic viscosity (Eqs 2–4)", "Pa·s", 0.0, False, math.inf),
    "s0": FieldInfo("decay length of the protrusion stress along the free surface (Eq 8)", "µm",
                    0.0, False, math.inf),
    "sigma_prot_max": FieldInfo("maximal protrusion stress (Eq 11)", "Pa", 0.0, True, math.inf),
    "t0": FieldInfo("decay time of the protrusion after the latest new bond (Eq 13)", "s",
                    0.0, False, math.inf),
    "sigma_o": FieldInfo("adhesion stress scale (Eq 6)", "Pa", 0.0, True, math.inf),
    "D0": FieldInfo("range of the adhesion potential; ligand plane depth below the contact plane (Eq 6)",
                    "µm", 0.0, False, math.inf),
    "rho_l": FieldInfo("ligand density (Eqs 6, 12)", "µm⁻²", 0.0, True, math.inf),
    "kBT": FieldInfo("thermal energy (Eq 12)", "J", 0.0, False, math.inf),
    "kappa_b": FieldInfo("membrane bending modulus (Eq 12)", "J", 0.0, False, math.inf),
    "receptor_density": FieldInfo("receptor density of the receptor-limited variant (Fig 8B)", "µm⁻²",
                                  0.0, False, math.inf),
    "receptor_sharpness": FieldInfo("exponent p of the soft minimum of ligand and receptor densities",
                                    "", 1.0, True, math.inf),
    "A_trans_dA": FieldInfo("contact-area excess over A_c,trans at which the protrusion saturates (Eq 11)",
                            "µm²", 20.0, False, math.inf),
    "A_trans_ref": FieldInfo("area dividing A_c in Eq 11's lower branch (a guess of A_c,trans, "
                             "which a first pass replaces, unless the model's lower_reference is 'fixed')", "µm²",
                             0.0, False, math.inf),
    "contact_radius0": FieldInfo("initial contact radius of the resting sphere", "µm", 0.0, False, math.inf),
    "site_shift": FieldInfo("lateral shift of the discrete ligand rings", "(fraction of the site spacing)",
                            0.0, True, 1.0),
}
"""Meaning, unit and allowed range of every `Params` field, in declaration order (what `validate`
checks, and what a parameter table shows). `site_shift`'s unit is a description in parentheses."""
assert tuple(FIELDS) == names(), "FIELDS must list every Params field, in order"


def _describe_range(lower, inclusive, upper, unit):
    bracket = "[" if inclusive else "("
    upper_text = "∞)" if math.isinf(upper) else f"{upper:g}]"
    return f"{bracket}{lower:g}, {upper_text}" + (f" {unit}" if unit else "")


def validate(params):
    """Check concrete values; a `ValueError` names the parameter, its value and the allowed range.

    Call it at entry points, before compiling: it reads values with numpy and so needs concrete
    (not traced) fields. Array-valued fields (a batch for `vmap`) are checked element by element.
    Besides each field's range, the initial contact radius must lie below the resting radius d0/2.

    **Returns:** `params`, unchanged.
    """
    for name in names():
        value = getattr(params, name)
        try:
            array = np.asarray(value, dtype=float)
        except Exception as error:  # a tracer, or something that is not a number
            raise ValueError(
                f"parameter {name} = {value!r} is not a concrete number (validate before jit/vmap)"
            ) from error
        field = FIELDS[name]
        allowed = field.allowed()
        bad_lower = array < field.lower if field.lower_inclusive else array <= field.lower
        bad = ~np.isfinite(array) | bad_lower | (array > field.upper)
        if np.any(bad):
            shown = float(array[bad].flat[0]) if array.ndim else float(array)
            raise ValueError(
                f"parameter {name} = {shown!r} is outside its allowed range {allowed}"
                + ("" if np.all(np.isfinite(array)) else " (values must be finite)")
            )
    radius = np.asarray(params.contact_radius0, dtype=float)
    half = 0.5 * np.asarray(params.d0, dtype=float)
    if np.any(radius >= half):
        raise ValueError(
            f"parameter contact_radius0 = {float(np.max(radius))!r} µm must be below the resting "
            f"radius d0/2 = {float(np.min(half))!r} µm"
        )
    return params


def params_from_strings(base, assignments):
    """Apply CLI-style `name=value` strings to `base` and validate the result.

    **Arguments:**
    - `base`: a `Params`.
    - `assignments`: iterable of strings like `"s0=0.4"` (spaces around `=` allowed; a later
      assignment to the same name wins).

    **Returns:** the new, validated `Params`. Raises `ValueError` for a malformed string, an unknown
    name (listing the valid names), a non-numeric value or a value out of range.
    """
    changes = {}
    for text in assignments:
        name, sep, value_text = str(text).partition("=")
        name, value_text = name.strip(), value_text.strip()
        if not sep or not name or not value_text:
            raise ValueError(f"expected name=value, got {text!r}")
        if name not in names():
            raise ValueError(f"unknown parameter {name!r}; valid names: {', '.join(names())}")
        try:
            changes[name] = float(value_text)
        except ValueError:
            raise ValueError(
                f"parameter {name}: value {value_text!r} is not a number (in {text!r})"
            ) from None
    return validate(base.replace(**changes))
