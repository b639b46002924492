"""Model versions as values: stresses and a contact rule composed, each rule a parameter."""

import numpy as np
import pytest

import jaxspread as js
from jaxspread.physics import laws


def test_the_named_versions_are_compositions_of_stresses_and_a_contact_rule():
    kinds = {name: (tuple(type(s).__name__ for s in js.get_model(name).stresses), type(js.get_model(name).contact))
             for name in js.MODELS}
    assert kinds == {
        "brownian": (("Cortex", "Adhesion"), js.ContinuumContact),
        "protrusive": (("Cortex", "Protrusion"), js.ContinuumContact),
        "protrusive-adhesion": (("Cortex", "Protrusion", "Adhesion"), js.ContinuumContact),
        "discrete": (("Cortex", "Protrusion"), js.DiscreteContact),
        "discrete-receptor": (("Cortex", "Protrusion"), js.DiscreteContact),
    }
    assert js.get_model("discrete-receptor").contact.receptor_limited
    assert [js.get_model(n).uses_density for n in js.MODELS] == [True, False, True, True, True]
    assert [js.get_model(n).discrete for n in js.MODELS] == [False, False, False, True, True]


def test_bad_compositions_and_names_raise_clear_errors():
    with pytest.raises(TypeError, match="abstract"):
        js.Stress()
    with pytest.raises(TypeError, match="abstract"):
        js.ContactRule()
    with pytest.raises(TypeError, match="must be a ContactRule"):
        js.Model("x", (js.Cortex(),), "continuum", 1.0)
    with pytest.raises(TypeError, match="tuple of Stress"):
        js.Model("x", (js.Cortex(), "adhesion"), js.ContinuumContact(), 1.0)
    with pytest.raises(ValueError, match="unknown model 'zipper'; choose one of brownian"):
        js.get_model("zipper")
    with pytest.raises(ValueError, match="bond_width must be > 0"):
        js.get_model("discrete", bond_width=-1.0)
    # A width traced inside jit (tests/test_convergence.py sweeps widths in one compile) has no
    # value to check: the model builds.
    import jax

    assert float(jax.jit(lambda w: js.get_model("discrete", bond_width=w).contact.bond_width)(2e-4)) == 2e-4


def test_the_protrusion_clock_belongs_to_the_discrete_contact_rule():
    """Eq 13: the applied amplitude is Eq 11's times the latest bond's clock, only with `transient`."""
    params = js.Params()
    ratio, area, area_trans = 1.3, 60.0, 55.0
    eq11 = params.sigma_prot_max * float(laws.protrusion_fraction(
        ratio, area, area_trans, lower_reference_area=params.A_trans_ref, saturation_area=params.A_trans_dA))
    bonds = np.array([1.0, 1.0, 0.0])
    clocks = np.array([0.2, 0.45, 0.0])  # the second ring bonded latest
    transient = js.get_model("discrete")
    steady = js.Model("steady", transient.stresses, js.DiscreteContact(transient=False), 1660.0)
    continuum = js.get_model("protrusive")
    assert float(transient.amplitude(params, ratio, area, area_trans, (bonds, clocks))) == pytest.approx(0.45 * eq11)
    assert float(steady.amplitude(params, ratio, area, area_trans, (bonds, clocks))) == pytest.approx(eq11)
    assert float(continuum.amplitude(params, ratio, area, area_trans, ())) == pytest.approx(eq11)
    assert float(js.get_model("brownian").amplitude(params, ratio, area, area_trans, ())) == 0.0


def test_the_discrete_rule_rejects_densities_outside_its_ring_array():
    rule = js.DiscreteContact(max_density=25000.0)
    rule.check(js.Params(rho_l=25000.0))
    for rho in (0.0, 25000.1, 1e6):
        with pytest.raises(ValueError, match=r"outside the discrete model's range \(0, 25000\] µm⁻²"):
            rule.check(js.Params(rho_l=rho))
    # Receptor-limited: the site density is the soft minimum with the receptors, so a ligand
    # density above the array is allowed while the receptors bound it.
    js.DiscreteContact(receptor_limited=True).check(js.Params(rho_l=1e5, receptor_density=1000.0))
    js.ContinuumContact().check(js.Params(rho_l=0.0))


def test_eq11_as_the_reference_codes_it():
    # REFERENCE §3.2 (continuum runs): sharp switch at X = 1.26, the table area in both branches,
    # P capped at 1; values by hand: 0.05 + 0.3·50/98.15754 and 0.35 + 0.65·(60/120)^½.
    a_ref = 98.15754
    assert float(laws.protrusion_fraction_sharp(1.2, 50.0, a_ref)) == pytest.approx(0.05 + 0.3 * 50 / a_ref)
    assert float(laws.protrusion_fraction_sharp(1.3, a_ref + 60.0, a_ref)) == pytest.approx(0.35 + 0.65 * 0.5**0.5)
    assert float(laws.protrusion_fraction_sharp(1.3, a_ref - 5.0, a_ref)) == pytest.approx(0.35)
    assert float(laws.protrusion_fraction_sharp(1.5, a_ref + 500.0, a_ref)) == 1.0
    model = js.get_model("protrusive", eq11="reference")
    assert model.passes == 1 and model.protrusion.lower_reference == "fixed"
    params = js.Params(A_trans_ref=a_ref)
    # The latched area (third argument) is not used: A_trans_ref is the table value.
    got = model.protrusion.amplitude(params, 1.3, a_ref + 60.0, 110.0)
    assert float(got) == pytest.approx(params.sigma_prot_max * (0.35 + 0.65 * 0.5**0.5))
    with pytest.raises(ValueError, match="lower_reference='fixed'"):
        js.Protrusion("consistent", "reference")
