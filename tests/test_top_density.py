"""The Brownian zipper at the paper's top ligand density, 10⁴ µm⁻² (issue 27; docs/numerics.md §8).

The failure mechanism: near the contact line the membrane foot is nearly vertical and the flow
runs down it tangentially, toward the no-slip contact point. Advected with the full velocity, the
node next to the contact line is carried through the substrate in one step, and the contact
rule reads that as advance: the advance depends on the step (none at half the step), the run
drifts and then fails.

The fix (`timeloop.contact_advection`): the nodes next to the contact line move with their normal
velocity only. The CI test below is the mechanism at one state. The slow test is the mesh and
step independence of the whole run, which still fails: from 7 to 30 s the contact line advances
by stick-slip whose timing depends on mesh and step (docs/numerics.md §8 has the numbers).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread import Config, Defect, Params, Status, get_model, simulate
from jaxspread.numerics.stepping import SemiImplicit
from jaxspread.simulation.timeloop import SUBSTRATE_DEPTH, State, Stepper, contour_defect

# A state of the default run (24 + 12 elements, force form) at t = 60.09 s: vertical foot,
# node N−1 18 nm above the substrate moving down the foot at 0.3 µm/s (benchmarks/brownian_top_density.py).
FOOT_R = [0.0, 0.5719016423257685, 1.139926377547123, 1.701077968576502, 2.2508223738912276, 2.787258692906873, 3.3058273298515854, 3.8056803934894825, 4.282205621112577, 4.735572490081653, 5.162334847101267, 5.563093129405661, 5.933855913668245, 6.276007734459687, 6.589090711137637, 6.873467650073087, 7.123989260234384, 7.342744884321733, 7.534969449109732, 7.69716648326457, 7.819129192918558, 7.903614307334926, 7.962632163944113, 7.99045317340988, 7.990905902629546]
FOOT_Z = [2.993231066231207, 2.9801862120603735, 2.9376359280620163, 2.8742293676817514, 2.782105528623828, 2.6714424543346555, 2.5371361389320137, 2.3889140485091196, 2.222407661650893, 2.047098726955112, 1.8618063221628618, 1.6742556893340779, 1.4817789944770328, 1.2919235913676241, 1.107973039964423, 0.9339148223259456, 0.7648640117195562, 0.6068875668100436, 0.4695594528514064, 0.3497953868324943, 0.23722325359213223, 0.13844440985258008, 0.06628369319264656, 0.01765737931085515, 0.0]


def _advance(fraction):
    model = get_model("brownian")
    params = Params(rho_l=10000.0, mu=model.viscosity)
    stepper = Stepper(model, Config())
    z = jnp.zeros(())
    state = State(jnp.asarray(60.0855), jnp.asarray(FOOT_R), jnp.asarray(FOOT_Z), (), jnp.asarray(100.0),
                  jnp.zeros((), int), z, jnp.zeros((), int), jnp.asarray(fraction), z, jnp.zeros((), int),
                  -jnp.ones((), int), z)
    new, _ = jax.jit(lambda s: stepper.advance(s, params, jnp.asarray(600.0)))(state)
    assert int(new.status) == 0
    return float(new.t - state.t), float(new.r[-1] - state.r[-1])


OPEN = pytest.mark.xfail(strict=True, reason="stick-slip at 7–30 s differs by more than 2 % across mesh and step (docs/numerics.md §8)")


def test_contact_advance_does_not_depend_on_the_step():
    """The contact line's advance per unit time from one state: the same for Δt and Δt/2 (to 1 nm/s).

    Before the fix one Courant step advanced R_c by 2.2 nm (28 nm/s) and half of it by nothing.
    """
    dt1, dr1 = _advance(1.0)
    dt2, dr2 = _advance(0.5)
    assert dt2 == pytest.approx(0.5 * dt1)
    assert abs(dr1 / dt1 - dr2 / dt2) < 1e-3, (dr1, dt1, dr2, dt2)  # µm/s


T_SAVE = np.concatenate([[0.0], np.arange(1.0, 601.0, 3.0)])


def _area(model, n_free=24, scale=1.0):
    params = Params(rho_l=10000.0, mu=model.viscosity)
    # The default budget (8 × step_budget) is not enough here: at the plateau the Courant step stays at
    # ~0.04 s (docs/numerics.md §8), 16533 steps to 600 s at 24 elements, 35856 at 48.
    config = Config(n_free=n_free, n_disk=n_free // 2, step=SemiImplicit(courant=0.15 * scale), dt_max=scale,
                    max_steps=100_000)
    traj = simulate(params, model, T_SAVE, config)
    assert int(traj.status) == 0, traj.message()
    return traj.contact_area


@pytest.mark.slow
@OPEN
@pytest.mark.parametrize("adhesion", ["force"])
def test_top_density_runs_to_600_s_independent_of_mesh_and_step(adhesion):
    """To 600 s at 10⁴ µm⁻²: default, 2× elements and half the step agree within 2 % from 1 s on."""
    model = get_model("brownian", adhesion=adhesion)
    base = _area(model)
    for other in (_area(model, n_free=48), _area(model, scale=0.5)):
        rel = np.abs(other[1:] / base[1:] - 1.0)
        assert np.max(rel) < 0.02, (np.max(rel), T_SAVE[1:][np.argmax(rel)])


def test_contour_defect_names_the_first_failed_check_and_its_node():
    """Each check of a proposed step, alone and in order of precedence (`timeloop.contour_defect`)."""
    r = np.linspace(0.0, 5.0, 9)
    z = np.linspace(3.0, 0.0, 9)

    def defect(r, z, dt=0.1):
        code, node, value = contour_defect(jnp.asarray(r), jnp.asarray(z), jnp.asarray(dt))
        return Defect(int(code)), int(node), float(value)

    assert defect(r, z) == (Defect.NONE, -1, 0.0)
    below = z.copy()
    below[[3, 5]] = -0.06, -0.2  # the deeper one is named
    assert defect(r, below) == (Defect.SUBSTRATE, 5, -0.2)
    shallow = z.copy()
    shallow[4] = -0.04  # within SUBSTRATE_DEPTH: the contact rule's input, not a defect
    assert defect(r, shallow)[0] == Defect.NONE
    across = r.copy()
    across[2] = -0.01
    assert defect(across, below) == (Defect.AXIS, 2, -0.01)  # before the substrate check
    assert defect(r.copy(), z, dt=0.0) == (Defect.STEP, -1, 0.0)
    broken = across.copy()
    broken[6] = np.nan
    code, node, value = defect(broken, below, dt=np.nan)
    assert (code, node) == (Defect.NONFINITE, 6) and np.isnan(value)
    pole = r.copy()
    pole[0] = -1e-3  # the pole is held on the axis; its r is not checked
    assert defect(pole, z)[0] == Defect.NONE


def test_a_failed_run_says_which_node_failed_and_keeps_what_it_computed():
    """Beyond the paper (10⁵ µm⁻², 8 elements) the Brownian zipper's surface sinks into the
    substrate at about 6 s: the run ends with the place and the quantity, and the save times it
    reached before that keep their values."""
    model = get_model("brownian")
    t_save = np.linspace(0.5, 10.0, 20)
    traj = simulate(Params(rho_l=1e5, mu=model.viscosity), model, t_save, Config(n_free=8, n_disk=4))
    assert Status(int(traj.status)) == Status.INVALID_CONTOUR
    assert Defect(int(traj.fail_check)) == Defect.SUBSTRATE
    assert 0 < int(traj.fail_node) < 8 and float(traj.fail_value) < -SUBSTRATE_DEPTH
    message = traj.message()
    assert f"node {int(traj.fail_node)} of the free surface's 0…8" in message and "below the substrate" in message
    reached = t_save < float(traj.fail_time)
    assert reached.any() and not reached.all()
    assert np.all(np.isfinite(traj.contact_area[reached])) and np.all(np.isnan(traj.contact_area[~reached]))
