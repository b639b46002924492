"""Convergence of spreading trajectories: soft → sharp bond rule, and resolution (docs/numerics.md §3, §4.6).

- The discrete model's soft bond rule (`DiscreteContact(bond_width=w)`, b = σ((d_thresh − h)/w))
  converges to the sharp rule (bond when h ≤ d_thresh) as w shrinks, and the default width
  (0.2 nm) is within 1 % of that limit in contact area. The continuum contact rule has no width
  to shrink: it advances the contact line to the exact first crossing of the advected spectral
  curve with z = 0 (see `jaxspread.physics.contact`), so the continuum models already run the sharp rule.
- The protrusive zipper's contact area at the default `Config` is within 1 % of a run with twice
  the elements and a quarter of the Courant number and of Δt_max.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread import Config, Params, SemiImplicit, get_model, make_simulator
from jaxspread.physics.models import discrete

pytestmark = pytest.mark.slow

SHARP = 1e-7  # µm (1e-4 nm, five orders below d_thresh ≈ 3–13 nm): numerically the step function
WIDTHS = (2e-3, 2e-4, 1.25e-5)  # µm: 2 nm, the default 0.2 nm, 0.0125 nm
SHIFTS = 4


def test_discrete_bond_rule_converges_to_sharp_rule():
    # Reduced resolution and 120 s (through the sigmoid's steep part into the slowdown) keep this
    # within CI's time. The observable is the paper's: the mean over lateral shifts of the rings
    # (Fig 7B), at the default density 1000 µm⁻². Relative differences are taken from 10 s on
    # (A_c ≳ 15 µm²): before that one ring more or less is a large fraction of a tiny area.
    assert discrete().contact.bond_width == WIDTHS[1]
    config = Config(n_free=24, n_disk=12, max_steps=1200)
    t_save = jnp.arange(0.0, 121.0, 2.0)
    late = np.asarray(t_save) >= 10.0

    @jax.jit
    def mean_area(width, params):
        # The width is a traced leaf of the model: one compile for every width.
        run = make_simulator(discrete(bond_width=width), config)

        def shifted(shift):
            return run(eqx.tree_at(lambda p: p.site_shift, params, shift), t_save)

        traj = jax.vmap(shifted)(jnp.arange(SHIFTS) / SHIFTS)
        return jnp.mean(traj.contact_area, axis=0), traj.status

    def area(width):
        a, status = mean_area(jnp.asarray(width), Params())
        assert np.all(np.asarray(status) == 0)
        return np.asarray(a)

    sharp = area(SHARP)
    errors = [np.max(np.abs(area(w)[late] / sharp[late] - 1)) for w in WIDTHS]
    # Measured (24 elements, 120 s): 1.4e-2 (2 nm), 9.4e-3 (0.2 nm), 2.0e-3 (0.0125 nm).
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 3e-3, errors
    assert errors[1] < 1e-2, errors  # the default is within 1 % of the sharp rule


def test_default_config_is_within_1_percent_of_refined_run():
    # docs/numerics.md §4.6 (Fig 5B's trajectory): the default Config against 2× the elements with ¼ of
    # the Courant number, Δt_max and the contact-advance limit, protrusive zipper over 0–200 s, from 10 s on
    # (`benchmarks/trajectory_convergence.py` measures every model).
    model = get_model("protrusive")
    t_save = jnp.arange(0.0, 201.0, 10.0)
    default = Config()
    fine = dataclasses.replace(default, n_free=2 * default.n_free, n_disk=2 * default.n_disk,
                               step=SemiImplicit(courant=default.step.courant / 4), dt_max=default.dt_max / 4,
                               contact_advance=default.contact_advance / 4)
    fine = dataclasses.replace(fine, max_steps=3 * fine.budget(200.0))  # ~4100 steps needed
    areas = []
    for config in (default, fine):
        traj = jax.jit(make_simulator(model, config, 200.0))(Params(mu=model.viscosity), t_save)
        assert int(traj.status) == 0, traj.message()
        areas.append(np.asarray(traj.contact_area))
    change = np.abs(areas[0][1:] / areas[1][1:] - 1)
    assert np.max(change) < 1e-2, change
