"""The paper's model versions as values: a tuple of surface stresses and a contact rule.

A `Model` says which stresses act on the free surface (Eq 4) and which rule moves the contact
line; the time loop (`timeloop`) asks it for tractions and the protrusion amplitude and never
branches on a model's name. A version that differs from another in one rule differs in one
field.

| name                  | stresses                          | contact rule                  | µ (Pa·s) |
|-----------------------|-----------------------------------|-------------------------------|----------|
| `brownian`            | cortex, adhesion (Eq 6)           | `ContinuumContact`            | 200      |
| `protrusive`          | cortex, protrusion (Eqs 8, 11)    | `ContinuumContact`            | 1660     |
| `protrusive-adhesion` | cortex, protrusion, adhesion      | `ContinuumContact`            | 1660     |
| `discrete`            | cortex, protrusion                | `DiscreteContact` (Eqs 12–13) | 1660     |
| `discrete-receptor`   | cortex, protrusion                | `DiscreteContact(receptor_limited=True)` | 1660 |
"""

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from . import geometry as geo
from . import laws
from . import stresses
from .adhesion import adhesion_stress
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
    (Eq 13 for the discrete sites, 1 otherwise).
    """

    def traction(self, seg, r, z, params, frozen):
        nr, nz = geo.node_normals(seg, r, z)
        s = geo.arc_length(seg, r, z)
        return stresses.protrusion_stress(frozen.amplitude, s, s[-1], params.s0, nr, nz)

    def amplitude(self, params, ratio, contact_area, area_trans):
        """σ_prot,max·P(X, A_c, A_c,trans) of Eq 11 (Pa)."""
        fraction = laws.protrusion_fraction(
            ratio, contact_area, area_trans, lower_reference_area=params.A_trans_ref,
            saturation_area=params.A_trans_dA,
        )
        return params.sigma_prot_max * fraction


class Adhesion(Stress):
    """Continuum adhesion stress toward the ligand plane (Eq 6), at the step's contact radius."""

    local: ClassVar[bool] = True

    def traction(self, seg, r, z, params, frozen):
        return adhesion_stress(r, z, frozen.contact_radius, params.rho_l, params.sigma_o, params.D0)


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
    def discrete(self):
        """Whether ligand sits on discrete rings (then `site_shift` and the bond width apply)."""
        return self.contact.discrete

    @property
    def uses_density(self):
        """Whether the ligand density `rho_l` enters the model (adhesion stress or bond sites)."""
        return self.discrete or any(isinstance(s, Adhesion) for s in self.stresses)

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


def brownian():
    """Brownian zipper (Figs 3, 4): adhesion-driven spreading of a passive drop."""
    return Model("brownian", (Cortex(), Adhesion()), ContinuumContact(), 200.0)


def protrusive():
    """Protrusive zipper without adhesion stress (Fig 5): contact is still irreversible."""
    return Model("protrusive", (Cortex(), Protrusion()), ContinuumContact(), 1660.0)


def protrusive_adhesion():
    """Protrusive zipper with continuum adhesion (Fig 6)."""
    return Model("protrusive-adhesion", (Cortex(), Protrusion(), Adhesion()), ContinuumContact(), 1660.0)


def discrete(receptor_limited=False, bond_width=2e-4, max_density=25000.0):
    """Protrusive zipper with discrete adhesion sites (Figs 7, 8); optionally receptor-limited.

    `bond_width` (µm) is the width of the soft bond rule; `max_density` (µm⁻²) sizes the ring
    array (static). The lateral shift of the rings is `Params.site_shift`.
    """
    contact = DiscreteContact(bond_width=bond_width, max_density=max_density, receptor_limited=receptor_limited)
    name = "discrete-receptor" if receptor_limited else "discrete"
    return Model(name, (Cortex(), Protrusion()), contact, 1660.0)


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
