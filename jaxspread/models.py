"""The paper's four model versions as configurations of one simulator (MODEL.md table).

A `Model` is a value: which stresses act on the free surface and which contact rule moves the
contact line. The time step (`simulate`) never branches on a model name.

| name                  | protrusion            | adhesion          | contact  | µ (Pa·s) |
|-----------------------|-----------------------|-------------------|----------|----------|
| `brownian`            | off                   | continuum (Eq 6)  | crossing | 200      |
| `protrusive`          | Eqs 8, 11             | off               | crossing | 1660     |
| `protrusive-adhesion` | Eqs 8, 11             | continuum (Eq 6)  | crossing | 1660     |
| `discrete`            | Eqs 8, 11, 13         | discrete sites    | bonds    | 1660     |
"""

import equinox as eqx

from .contact import ContinuumContact, DiscreteContact


class Model(eqx.Module):
    """One model version: stresses and contact rule.

    **Fields:**
    - `protrusion`: protrusion stress of Eqs 8 and 11 on/off.
    - `transient`: protrusion decays after the latest new bond (Eq 13).
    - `adhesion`: continuum adhesion stress (Eq 6) on/off.
    - `contact`: `ContinuumContact()` or `DiscreteContact(...)`.
    - `viscosity`: the paper's viscosity for this version (Pa·s), used as default `mu`.
    """

    name: str = eqx.field(static=True)
    protrusion: bool = eqx.field(static=True)
    transient: bool = eqx.field(static=True)
    adhesion: bool = eqx.field(static=True)
    contact: eqx.Module
    viscosity: float = eqx.field(static=True)

    @property
    def discrete(self):
        """Whether ligand sits on discrete rings (then `site_shift` and the bond width apply)."""
        return isinstance(self.contact, DiscreteContact)

    @property
    def uses_density(self):
        """Whether the ligand density `rho_l` enters the model (adhesion stress or bond sites)."""
        return self.adhesion or self.discrete


def brownian():
    """Brownian zipper (Figs 3, 4): adhesion-driven spreading of a passive drop."""
    return Model("brownian", False, False, True, ContinuumContact(), 200.0)


def protrusive():
    """Protrusive zipper without adhesion stress (Fig 5): contact is still irreversible."""
    return Model("protrusive", True, False, False, ContinuumContact(), 1660.0)


def protrusive_adhesion():
    """Protrusive zipper with continuum adhesion (Fig 6)."""
    return Model("protrusive-adhesion", True, False, True, ContinuumContact(), 1660.0)


def discrete(receptor_limited=False, bond_width=2e-4, max_density=25000.0):
    """Protrusive zipper with discrete adhesion sites (Figs 7, 8); optionally receptor-limited.

    `bond_width` (µm) is the width of the soft bond rule; `max_density` (µm⁻²) sizes the ring
    array (static). The lateral shift of the rings is `Params.site_shift`.
    """
    contact = DiscreteContact(bond_width=bond_width, max_density=max_density, receptor_limited=receptor_limited)
    return Model("discrete-receptor" if receptor_limited else "discrete", True, True, False, contact, 1660.0)


MODELS = {
    "brownian": brownian,
    "protrusive": protrusive,
    "protrusive-adhesion": protrusive_adhesion,
    "discrete": discrete,
    "discrete-receptor": lambda **kw: discrete(receptor_limited=True, **kw),
}


def get_model(name, **options):
    """The model version called `name` (one of `MODELS`)."""
    try:
        return MODELS[name](**options)
    except KeyError:
        raise ValueError(f"unknown model {name!r}; choose one of {', '.join(MODELS)}") from None
