"""A short trajectory of every model version at coarse resolution: what must hold at any resolution.

Each version runs once (8 + 4 elements, the first 5 s after contact, default parameters and the
version's viscosity; ρ_l = 10,000 µm⁻² for the discrete versions, where the rings are dense) and the
tests read the trajectory: it reaches t_end, conserves volume, the contact line only advances, the
reported tension is Eq 1 at the reported cell area, and the stresses act as the version says. The
paper's long runs at fine resolution are in test_models.py and test_convergence.py (`slow`).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread import MODELS, Config, Params, get_model, make_simulator
from jaxspread.physics import laws

T_END = 5.0  # s
T_SAVE = np.linspace(0.0, T_END, 11)
CONFIG = Config(n_free=8, n_disk=4)
PROTRUSIVE = {"protrusive", "protrusive-adhesion", "discrete", "discrete-receptor"}  # the paper's table


@functools.cache
def trajectory(name):
    model = get_model(name)
    params = Params(mu=model.viscosity, rho_l=10000.0 if model.discrete else 1000.0)
    traj = jax.jit(make_simulator(model, CONFIG, T_END))(params, jnp.asarray(T_SAVE))
    return params, jax.tree_util.tree_map(np.asarray, traj)


@pytest.mark.parametrize("name", list(MODELS))
def test_short_trajectory(name):
    """Reaches t_end, conserves volume, only advances, follows Eq 1, protrudes as the version says."""
    params, traj = trajectory(name)
    assert int(traj.status) == 0, name  # reached t_end within the step budget
    assert np.all(np.isfinite(traj.contact_area)) and np.all(np.isfinite(traj.r))
    # Volume: the flow is incompressible, so the per-step correction only mops up the
    # discretization error, ~2e-4 at 8 elements (test_models.py bounds it by 1e-4 at 32).
    assert np.max(np.abs(traj.volume / params.volume0 - 1)) < 1e-3
    assert np.max(traj.volume_correction) < 1e-3
    # Contact is irreversible: the contact area never shrinks, and the cell spreads.
    a = traj.contact_area
    assert np.all(np.diff(a) >= -1e-9 * a[1:]), a
    assert a[-1] > 50 * a[0] and a[-1] > 5.0, a  # µm²: from a point contact to several µm²
    # The cortex: the reported tension is Eq 1 at the reported (apparent) cell area.
    expected = laws.tension(jnp.asarray(traj.cell_area / params.cell_area0))
    np.testing.assert_allclose(traj.tension, np.asarray(expected), rtol=1e-10)
    # Protrusion acts only in the protrusive versions.
    assert set(MODELS) == PROTRUSIVE | {"brownian"}
    if name in PROTRUSIVE:
        # Eq 11: the protrusive stress is on from the first contact and grows with the contact.
        assert np.all(traj.protrusion > 0), traj.protrusion
        assert traj.protrusion[-1] > traj.protrusion[0]
    else:
        assert np.all(traj.protrusion == 0), traj.protrusion


def test_brownian_zipper_is_fastest_at_first_contact():
    # Fig 3B–C: adhesion alone pulls hardest while the contact is smallest.
    _, traj = trajectory("brownian")
    rate = np.diff(traj.contact_area) / np.diff(T_SAVE)
    assert np.argmax(rate) == 0, rate


def test_continuum_adhesion_speeds_protrusive_spreading():
    # Fig 6A: adding the continuum adhesion stress to the protrusive zipper spreads it faster.
    _, plain = trajectory("protrusive")
    _, adhesive = trajectory("protrusive-adhesion")
    assert np.all(adhesive.contact_area[1:] > plain.contact_area[1:])


def test_eq11_lower_branch_divides_by_the_runs_own_transition_area():
    # Protrusion(lower_reference="consistent"): the first pass from the guess A_trans_ref latches
    # A_c,trans, the second divides by it and latches it again. Guesses 20 µm² apart giving one
    # A_c,trans to 1e-4 (0.01 µm²) bound the slope of guess → latched area by 5e-4, so the run's
    # latched area equals the one its lower branch used to ~1e-6 µm²: a fixed point. The reference's
    # fixed 98.16 µm² is 2 % off it. 12 + 6 elements: at 8 + 4 the latched area jumps by ~5e-4
    # with the guess (contact-line jumps of the coarse curve).
    from jaxspread import simulate, stack_params

    config, t_save = Config(n_free=12, n_disk=6), np.linspace(0.0, 60.0, 7)
    first = simulate(stack_params([Params(A_trans_ref=a) for a in (90.0, 110.0)]), "protrusive", t_save, config)
    assert np.all(first.status == 0), first.message()
    a = first.transition_area
    assert abs(a[1] / a[0] - 1) < 1e-4, a
    assert abs(a[0] / Params().A_trans_ref - 1) > 0.01


@pytest.mark.parametrize("name", ["discrete", "protrusive"])
def test_while_loop_simulator_is_the_scan_and_stops_when_the_run_ends(name):
    """`make_simulator(reverse=False)` (a `lax.while_loop` that fills the save times as steps pass
    them) takes the scan's steps and gives its trajectory (to rounding, as amplified by the time
    loop), also with a budget far above need and under `vmap`, and the same forward-mode
    derivative; it reports an exhausted budget like the scan."""
    model = get_model(name)
    params, scan = trajectory(name)
    t = jnp.asarray(T_SAVE)
    fields = ("contact_area", "cell_area", "volume", "tension", "protrusion", "bound_sites", "r", "z")

    # Two compiled programs of the same loop differ in rounding (fusion, and programs loaded from
    # the compilation cache were compiled with other CPU flags), which the time loop amplifies to
    # 2e-5–2e-4 of the area (measured: one run's scan, its while loop, and either under vmap):
    # 1e-3 tells that apart from a run that took a step too many (~1 % of the area per step here),
    # kept another member's values or saved the wrong step. The step counts must agree exactly.
    def same(a, b, tol=1e-3):
        for f in fields:
            ref = np.asarray(getattr(a, f))
            scale = max(float(np.max(np.abs(ref))), 1e-300)
            np.testing.assert_allclose(np.asarray(getattr(b, f)), ref, rtol=0, atol=tol * scale, err_msg=f)

    run = make_simulator(model, Config(n_free=8, n_disk=4, max_steps=4 * int(scan.steps)), T_END, reverse=False)
    loop = jax.tree_util.tree_map(np.asarray, jax.jit(run)(params, t))
    same(scan, loop)
    assert int(loop.status) == 0 and int(loop.steps) == int(scan.steps)
    # Under vmap (the members end at different steps) against the vmapped scan, and each member
    # against its own run.
    batch = params.replace(s0=jnp.asarray([params.s0, 1.1 * params.s0]))
    both = jax.jit(run)(batch, t)
    assert [int(k) for k in both.steps] == [int(scan.steps), int(jax.jit(run)(batch.replace(s0=batch.s0[1]), t).steps)]
    same(jax.jit(make_simulator(model, CONFIG, T_END))(batch, t), both)
    same(scan, jax.tree_util.tree_map(lambda a: a[0], both))
    assert np.all(np.asarray(both.status) == 0)
    if name == "discrete":  # forward mode through the loop (two passes): the scan's tangent
        tangent = {}
        for reverse in (True, False):
            sim = make_simulator(model, CONFIG, T_END, reverse=reverse)

            def area(s0, sim=sim):
                return sim(params.replace(s0=s0), t).contact_area

            tangent[reverse] = np.asarray(jax.jit(lambda s0, f=area: jax.jvp(f, (s0,), (jnp.ones(()),))[1])(
                jnp.asarray(params.s0)))
        scale = float(np.max(np.abs(tangent[True])))
        assert scale > 0  # to the rounding the time loop amplifies (above)
        np.testing.assert_allclose(tangent[False], tangent[True], rtol=0, atol=1e-3 * scale)
    # Too small a budget: the run stops there and says so, as the scan does.
    short = jax.jit(make_simulator(model, Config(n_free=8, n_disk=4, max_steps=5), T_END, reverse=False))(params, t)
    assert int(short.status) == 3 and int(short.steps) == 5 and np.isnan(np.asarray(short.contact_area)[-1])
