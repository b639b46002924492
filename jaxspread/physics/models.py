"""The paper's model versions as values: a tuple of surface stresses and a contact rule.

A `Model` says which stresses act on the free surface (Eq 4) and which rule moves the contact
line; the time loop (`timeloop`) asks it for tractions and the protrusion amplitude and never
branches on a model's name. A version that differs from another in one rule differs in one
field.

| name                  | stresses                          | contact rule                  | µ (Pa·s) |
|-----------------------|-----------------------------------|-------------------------------|----------|
| `brownian`            | cortex, adhesion (Eq 6)¹          | `ContinuumContact`            | 200      |
| `protrusive`          | cortex, protrusion (Eqs 8, 11)    | `ContinuumContact`            | 1660     |
| `protrusive-adhesion` | cortex, protrusion, adhesion      | `ContinuumContact`            | 1660     |
| `discrete`            | cortex, protrusion                | `DiscreteContact` (Eqs 12–13) | 1660     |
| `discrete-receptor`   | cortex, protrusion                | `DiscreteContact(receptor_limited=True)` | 1660 |

¹ The continuum adhesion is the paper's force sum (`Adhesion`) or, with `adhesion="energy"`, the
energy-consistent traction (`AdhesionEnergy`), in `brownian` and `protrusive-adhesion`.
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..numerics import geometry as geo
from . import laws
from . import stresses
from .adhesion import CAP_ONSET, adhesion_energy_density, adhesion_stress, capped_energy, interaction_energy
from .analytic import spherical_cap, young_dupre_contact_area
from .contact import ContactRule, ContinuumContact, DiscreteContact


class Frozen(eqx.Module):
    """What a step holds fixed while it moves the nodes: the laws at the start of the step.

    `tension` τ (mN/m, Eq 1), `amplitude` the applied protrusion stress (Pa, Eqs 11, 13),
    `contact_radius` R_c (µm).
    """

    tension: object
    amplitude: object
    contact_radius: object


class Stress(eqx.Module):
    """A traction on the free surface, nodal (σ_r, σ_z) in Pa, as a function of the nodes.

    `local` stresses depend at each node on that node only (their Jacobian is block diagonal:
    `stepping` linearizes them node by node); the others depend on the whole curve.
    """

    local: ClassVar[bool] = False
    ligand: ClassVar[bool] = False  # whether it depends on the ligand density ρ_l

    @abc.abstractmethod
    def traction(self, seg, r, z, params, frozen: Frozen):
        """(σ_r, σ_z) at the nodes (r, z) of segment `seg` (Pa), the laws held at `frozen`."""


class Cortex(Stress):
    """Laplace stress of the cortex, −τ(κ_m + κ_a)·n (Eq 7), τ from the area law (Eq 1)."""

    def traction(self, seg, r, z, params, frozen):
        km, ka = geo.curvatures(seg, r, z)
        nr, nz = geo.node_normals(seg, r, z)
        return stresses.cortex_stress(frozen.tension, km, ka, nr, nz)


class Protrusion(Stress):
    """Protrusion stress σ_prot·e^(−(s_c − s)/s0)·n at the leading edge (Eq 8).

    Its amplitude σ_prot = σ_prot,max·P (Eq 11, `amplitude`), times the contact rule's activity
    (Eq 13 for the discrete sites, 1 otherwise). Eq 11's lower branch divides A_c by A_c,trans,
    the contact area at A_cell = 1.26 A_cell,0, which a causal run only knows once it gets
    there; it divides by `Params.A_trans_ref` instead, and `lower_reference` says what that is:
    - `"consistent"` (default, the paper's Eq 11): the A_c,trans of this very run, a fixed point
      found by running twice, the first run (stopped once the latch has frozen) from the guess
      `A_trans_ref` and the second from the A_c,trans it reached. The map from the guess to the
      latched area has slope ≈ 0.003 (a larger guess slows the early spreading, barely the
      area at X = 1.26), so the second run's latched area equals its A_trans_ref to ~1e-5.
      Derivatives (`make_simulator`) hold the handed-over A_c,trans fixed: they are those of
      `"fixed"` at A_trans_ref = A_c,trans. The derivative through the first run's spreading,
      which would add dA_c,trans/dθ, is not propagated: at 8 + 4 elements it is dominated by
      the contact line's jumps (1e7 against a finite difference of 67 for ∂ΣA_c/∂s0 over 10 s).
    - `"fixed"` (the reference code's choice): `A_trans_ref` as given (98.1575 µm²), one run.

    `eq11` is the law itself: `"smooth"` (default; the paper's smoothed Eq 11,
    `laws.protrusion_fraction`) or `"reference"`, Eq 11 as the reference code's continuum runs
    evaluate it (`laws.protrusion_fraction_sharp`: sharp, `A_trans_ref` in both branches; needs
    `lower_reference="fixed"`), to reproduce the authors' figures.
    """

    lower_reference: str = eqx.field(static=True, default="consistent")
    eq11: str = eqx.field(static=True, default="smooth")

    def __check_init__(self):
        if self.lower_reference not in ("consistent", "fixed"):
            raise ValueError(f"Protrusion.lower_reference must be 'consistent' or 'fixed', got {self.lower_reference!r}")
        if self.eq11 not in ("smooth", "reference"):
            raise ValueError(f"Protrusion.eq11 must be 'smooth' or 'reference', got {self.eq11!r}")
        if self.eq11 == "reference" and self.lower_reference != "fixed":
            raise ValueError("Protrusion(eq11='reference') divides by A_trans_ref in both branches: "
                             "use lower_reference='fixed'")

    @property
    def passes(self):
        """Runs of the time loop that make one trajectory (2 for the consistent A_c,trans)."""
        return 2 if self.lower_reference == "consistent" else 1

    def traction(self, seg, r, z, params, frozen):
        nr, nz = geo.node_normals(seg, r, z)
        s = geo.arc_length(seg, r, z)
        return stresses.protrusion_stress(frozen.amplitude, s, s[-1], params.s0, nr, nz)

    def amplitude(self, params, ratio, contact_area, area_trans):
        """σ_prot,max·P(X, A_c, A_c,trans) of Eq 11 (Pa), the lower branch over `A_trans_ref`."""
        if self.eq11 == "reference":
            return params.sigma_prot_max * laws.protrusion_fraction_sharp(
                ratio, contact_area, params.A_trans_ref, params.A_trans_dA)
        fraction = laws.protrusion_fraction(
            ratio, contact_area, area_trans, lower_reference_area=params.A_trans_ref,
            saturation_area=params.A_trans_dA,
        )
        return params.sigma_prot_max * fraction


class Adhesion(Stress):
    """Continuum adhesion stress toward the ligand plane (Eq 6), at the step's contact radius.

    The paper's form: the force −∇Φ summed over the ligand plane outside the contact disk,
    applied as a traction. It is not the variation of an adhesion energy, so its equilibria lie
    below Young–Dupré (`AdhesionEnergy`; docs/validation.md §3).
    """

    local: ClassVar[bool] = True
    ligand: ClassVar[bool] = True

    def traction(self, seg, r, z, params, frozen):
        return adhesion_stress(r, z, frozen.contact_radius, params.rho_l, params.sigma_o, params.D0)


class AdhesionEnergy(Stress):
    """Energy-consistent adhesion: the variation of ∫W(h) dA, −(W′(h)n_z + W(h)(κ_m + κ_a))·n.

    W is the interaction energy per membrane area with the whole ligand plane
    (`adhesion.interaction_energy`, W(D0) = −γ). The paper's force sum (`Adhesion`) differs from
    this traction by the surface divergence of W times the surface projector: this form makes
    the membrane a surface of local tension τ + W, so its equilibria satisfy Young–Dupré (Eq 10).

    Where the adhesion energy exceeds the tension (−W > τ near the contact line: at rest,
    τ = 10 µN/m, already for ρ_l ≳ 120 µm⁻²) the effective tension is negative and short waves
    grow without bound; bending, which would stop them, is not in the model. So W is capped
    smoothly (C¹, `adhesion.capped_energy`) at −(1 − `floor`)·τ: the membrane keeps at least
    `floor`·τ of tension, and the capped potential is still varied exactly. The cap only acts
    where −W > 0.95(1 − floor)τ, so the equilibrium is Young–Dupré's wherever γ stays below that
    at the equilibrium tension (ρ_l ≲ 330 µm⁻² at the defaults); above, Young–Dupré needs a
    contact zone shaped by bending, and `Model.check` rejects a passive model (no protrusion)
    whose Young–Dupré equilibrium lies there.
    """

    floor: float = eqx.field(static=True, default=0.1)
    ligand: ClassVar[bool] = True

    def traction(self, seg, r, z, params, frozen):
        km, ka = geo.curvatures(seg, r, z)
        nr, nz = geo.node_normals(seg, r, z)
        w, dw = interaction_energy(z, params.rho_l, params.sigma_o, params.D0)
        limit = (1.0 - self.floor) * stresses.MN_PER_M_PER_UM_IN_PA * frozen.tension
        w, dw = capped_energy(w, dw, limit)
        normal = -(dw * nz + w * (km + ka))
        return normal * nr, normal * nz

    def check_equilibrium(self, params):
        """`ValueError` if a passive drop's Young–Dupré equilibrium needs γ above the cap."""
        p = np.broadcast_arrays(*(np.asarray(v, float) for v in (
            params.rho_l, params.sigma_o, params.D0, params.d0)))
        for rho_l, sigma_o, d_0, cell_d0 in zip(*(np.ravel(a) for a in p)):
            gamma = float(adhesion_energy_density(rho_l, sigma_o, d_0))
            volume, area0 = np.pi * cell_d0**3 / 6.0, np.pi * cell_d0**2
            a_c = young_dupre_contact_area(gamma, volume, laws.tension, area0)
            tau = float(laws.tension(spherical_cap(a_c, volume)[2] / area0)) * stresses.MN_PER_M_PER_UM_IN_PA
            limit = CAP_ONSET * (1.0 - self.floor) * tau
            if gamma > limit:
                raise ValueError(
                    f"the energy form of adhesion cannot reach Young–Dupré at rho_l = {rho_l:g} µm⁻²: "
                    f"γ = {gamma:.1f} µJ/m² exceeds {limit:.1f} µN/m, {CAP_ONSET:g}(1 − floor) × the "
                    f"equilibrium tension (the contact zone's effective tension τ − γ is then near 0 or "
                    f"negative, and only bending, not in the model, would shape it); use the force "
                    f"form (adhesion='force')"
                )


ADHESION_FORMS = {"force": Adhesion, "energy": AdhesionEnergy}


def as_adhesion(adhesion):
    """An adhesion `Stress`: itself, or the one a form name ("force", "energy") names."""
    if isinstance(adhesion, str):
        try:
            return ADHESION_FORMS[adhesion]()
        except KeyError:
            raise ValueError(f"unknown adhesion form {adhesion!r}; choose one of {', '.join(ADHESION_FORMS)}") from None
    if not isinstance(adhesion, Stress) or not adhesion.ligand:
        raise TypeError(f"adhesion must be an adhesion Stress or one of {', '.join(ADHESION_FORMS)}")
    return adhesion


class Model(eqx.Module):
    """One model version.

    **Fields:**
    - `name`: its name (`MODELS`).
    - `stresses`: a tuple of `Stress` values (`Cortex()`, `Protrusion()`, `Adhesion()`).
    - `contact`: a `ContactRule` (`ContinuumContact()` or `DiscreteContact(...)`); it owns its
      memory (bonds) and the Eq 13 protrusion clock.
    - `viscosity`: the paper's viscosity for this version (Pa·s), used as default `mu`.
    """

    name: str = eqx.field(static=True)
    stresses: tuple
    contact: ContactRule
    viscosity: float = eqx.field(static=True)

    def __check_init__(self):
        if not all(isinstance(s, Stress) for s in self.stresses):
            raise TypeError("Model.stresses must be a tuple of Stress values")
        if not isinstance(self.contact, ContactRule):
            raise TypeError(f"Model.contact must be a ContactRule, got {type(self.contact).__name__}")

    @property
    def protrusion(self):
        """The `Protrusion` stress of this model, or None."""
        return next((s for s in self.stresses if isinstance(s, Protrusion)), None)

    @property
    def passes(self):
        """Runs of the time loop per trajectory: 2 where Eq 11's A_c,trans is found as a fixed point."""
        protrusion = self.protrusion
        return 1 if protrusion is None else protrusion.passes

    @property
    def discrete(self):
        """Whether ligand sits on discrete rings (then `site_shift` and the bond width apply)."""
        return self.contact.discrete

    @property
    def uses_density(self):
        """Whether the ligand density `rho_l` enters the model (adhesion stress or bond sites)."""
        return self.discrete or any(s.ligand for s in self.stresses)

    def amplitude(self, params, ratio, contact_area, area_trans, memory):
        """Applied protrusion stress at the leading edge (Pa): Eq 11 × the rule's activity (Eq 13)."""
        protrusion = self.protrusion
        if protrusion is None:
            return jnp.zeros(())
        return protrusion.amplitude(params, ratio, contact_area, area_trans) * self.contact.activity(memory)

    def tractions(self, seg, params, frozen):
        """The traction of Eq 4 as (spectral, local) functions of the nodes (local may be None)."""

        def total(group):
            if not group:
                return None

            def traction(r, z):
                fr = fz = 0.0
                for stress in group:
                    pr, pz = stress.traction(seg, r, z, params, frozen)
                    fr, fz = fr + pr, fz + pz
                return fr, fz

            return traction

        spectral = total([s for s in self.stresses if not s.local])
        local = total([s for s in self.stresses if s.local])
        if spectral is None:
            raise ValueError(f"model {self.name!r} has no curve-dependent stress (Cortex)")
        return spectral, local

    def check(self, params):
        """Concrete checks of `params` against this version (`ValueError`, one line)."""
        self.contact.check(params)
        if self.protrusion is None:
            for stress in self.stresses:
                if isinstance(stress, AdhesionEnergy):
                    stress.check_equilibrium(params)


def brownian(adhesion="force"):
    """Brownian zipper (Figs 3, 4): adhesion-driven spreading of a passive drop.

    `adhesion`: the paper's force sum (`"force"`, `Adhesion()`, Eq 6) or the energy-consistent
    traction (`"energy"`, `AdhesionEnergy()`).
    """
    return Model("brownian", (Cortex(), as_adhesion(adhesion)), ContinuumContact(), 200.0)


def _protrusion(lower_reference, eq11):
    """`Protrusion` of the factories: Eq 11 as the reference codes it implies its fixed lower area."""
    if eq11 == "reference" and lower_reference is None:
        lower_reference = "fixed"
    return Protrusion(lower_reference or "consistent", eq11)


def protrusive(lower_reference=None, eq11="smooth"):
    """Protrusive zipper without adhesion stress (Fig 5): contact is still irreversible.

    `lower_reference`: the A_c,trans of Eq 11's lower branch (`Protrusion`): this run's own
    (`"consistent"`, the default) or `Params.A_trans_ref` (`"fixed"`, the reference code's);
    `eq11="reference"`: Eq 11 as the reference code evaluates it (then `"fixed"`).
    """
    return Model("protrusive", (Cortex(), _protrusion(lower_reference, eq11)), ContinuumContact(), 1660.0)


def protrusive_adhesion(adhesion="force", lower_reference=None, eq11="smooth"):
    """Protrusive zipper with continuum adhesion (Fig 6); options as for `brownian`, `protrusive`."""
    return Model("protrusive-adhesion", (Cortex(), _protrusion(lower_reference, eq11), as_adhesion(adhesion)),
                 ContinuumContact(), 1660.0)


def discrete(receptor_limited=False, bond_width=2e-4, max_density=25000.0, lower_reference=None):
    """Protrusive zipper with discrete adhesion sites (Figs 7, 8); optionally receptor-limited.

    `bond_width` (µm) is the width of the soft bond rule; `max_density` (µm⁻²) sizes the ring
    array (static). The lateral shift of the rings is `Params.site_shift`. `lower_reference` as
    for `protrusive` (the reference's discrete runs smooth Eq 11 their own way, REFERENCE §3.2:
    `eq11="reference"`, its continuum coding, is not offered here).
    """
    contact = DiscreteContact(bond_width=bond_width, max_density=max_density, receptor_limited=receptor_limited)
    name = "discrete-receptor" if receptor_limited else "discrete"
    return Model(name, (Cortex(), _protrusion(lower_reference, "smooth")), contact, 1660.0)


MODELS = {
    "brownian": brownian,
    "protrusive": protrusive,
    "protrusive-adhesion": protrusive_adhesion,
    "discrete": discrete,
    "discrete-receptor": lambda **kw: discrete(receptor_limited=True, **kw),
}


def get_model(name, **options):
    """The model version called `name` (one of `MODELS`); `options` go to its constructor."""
    try:
        factory = MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown model {name!r}; choose one of {', '.join(MODELS)}") from None
    return factory(**options)


def as_model(model):
    """`model` itself, or the version a name refers to; a `TypeError` for anything else."""
    if isinstance(model, str):
        return get_model(model)
    if not isinstance(model, Model):
        raise TypeError(f"model must be a jaxspread.Model or one of {', '.join(MODELS)}; "
                        f"got {type(model).__name__}")
    return model
