"""Gradients of a trajectory loss against central finite differences (float64, docs/numerics.md §4.8).

A fixed time step (Courant and contact-advance limits far above it) keeps the time grid identical
between the perturbed runs, so finite differences see only the parameters' effect.

The fast suite checks forward mode (what the fits use: `jaxspread.inference.problem` takes `jax.jacfwd`) on a
short protrusive trajectory, and reverse and forward mode on a short discrete one (bonds and
protrusion clocks), at 8 + 4 elements. Reverse and forward mode for every model at 24 + 12
elements are long validation runs (`slow`): each compiles the simulator, its `jax.grad` and its
`jax.jacfwd`, minutes on 2 cores.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxspread import Config, Params, SemiImplicit, get_model, make_simulator


def make_loss(model_name, names, base, dt, t_end, n_free=24, n_disk=12):
    # Steps well inside the Courant limit of each model, but set by `dt` alone.
    config = Config(n_free=n_free, n_disk=n_disk, step=SemiImplicit(courant=1e6), dt_max=dt,
                    contact_advance=1e6,
                    max_steps=int(round(t_end / dt)) + 5)
    # Eq 11's lower branch over a fixed A_trans_ref: the gradient the consistent default returns
    # too (it holds its own A_c,trans fixed, `Protrusion`), without its first pass.
    options = {} if model_name == "brownian" else {"lower_reference": "fixed"}
    run = make_simulator(get_model(model_name, **options), config)
    t_save = jnp.linspace(0.0, t_end, 4)

    def loss(theta):
        params = base.replace(**{n: theta[i] for i, n in enumerate(names)})
        traj = run(params, t_save)
        return jnp.sum(traj.contact_area * jnp.arange(1.0, 5.0)) + 10.0 * traj.tension[-1]

    return loss


CASES = [  # model, parameters, base, values, Δt, t_end, relative FD step
    # The contact line's steps have kinks (a dip first touching the substrate) that central
    # differences at relative steps 1e-5 straddle for many values of s0; 1e-7 is below their
    # spacing and far enough above rounding (docs/numerics.md §8 has the counts).
    ("protrusive", ("s0", "sigma_prot_max", "mu"), Params(), (0.8, 3529.0, 1660.0), 0.05, 3.0, (1e-7,) * 3),
    ("brownian", ("rho_l", "sigma_o", "D0"), Params(mu=200.0, rho_l=300.0), (300.0, 368.5, 0.05), 0.005, 0.3, (1e-6,) * 3),
    # The sharp bond rule (width 0.2 nm) makes the loss wrinkle on relative scales ~1e-5 in
    # σ_prot,max and ρ_l: finite differences need steps below that. In t0 and σ_prot,max the
    # central differences converge onto reverse mode at second order until rounding takes over
    # (docs/numerics.md §4, item 8): their steps are 1e-5 and 1e-8, where rounding adds ~1e-5.
    ("discrete", ("t0", "sigma_prot_max", "rho_l"), Params(), (66.0, 3529.0, 1000.0), 0.05, 3.0, (1e-5, 1e-8, 1e-7)),
]


def check_against_finite_differences(loss, gradients, names, x0, rel_step):
    """Each gradient in `gradients` (label → array) agrees with central differences to 1e-4;
    every parameter is checked before a disagreement is reported (all of them in one message)."""
    for label, g in gradients.items():
        assert np.all(np.isfinite(g)), (label, g)
    wrong = []
    for i in range(len(names)):
        # Small steps: each step's contact advance has kinks (onset of a dip, a new bond) that a
        # large finite-difference step straddles.
        h = rel_step[i] * float(x0[i])
        e = jnp.zeros_like(x0).at[i].set(h)
        fd = (float(loss(x0 + e)) - float(loss(x0 - e))) / (2 * h)
        scale = max(abs(fd), 1e-8 * abs(float(loss(x0))) / float(x0[i]))
        wrong += [(label, names[i], float(g[i]), fd) for label, g in gradients.items()
                  if not abs(float(g[i]) - fd) < 1e-4 * scale]
    assert not wrong, wrong


def test_forward_mode_gradient_of_short_trajectory_matches_finite_differences():
    model_name, names, base, x0, dt, t_end, rel_step = CASES[0]
    loss = jax.jit(make_loss(model_name, names, base, dt, t_end, n_free=8, n_disk=4))
    x0 = jnp.asarray(x0)
    fwd = jax.jit(jax.jacfwd(make_loss(model_name, names, base, dt, t_end, n_free=8, n_disk=4)))(x0)
    assert np.all(np.abs(np.asarray(fwd)) > 0), fwd  # every parameter moves the loss
    check_against_finite_differences(loss, {"jacfwd": fwd}, names, x0, rel_step)


def test_discrete_gradients_forward_and_reverse_match_finite_differences():
    """The discrete model (Eq 12 bonds, Eq 13 clocks) at 8 + 4 elements: reverse and forward mode
    against central differences, each parameter at a step below the bond rule's wrinkles (t0
    moves the loss smoothly; σ_prot,max and ρ_l decide when rings bond)."""
    names, x0, rel_step = ("t0", "sigma_prot_max", "rho_l"), jnp.asarray((66.0, 3529.0, 1000.0)), (1e-4, 1e-6, 1e-6)
    make = lambda: make_loss("discrete", names, Params(), 0.05, 3.0, n_free=8, n_disk=4)  # noqa: E731
    rev = jax.jit(jax.grad(make()))(x0)
    fwd = jax.jit(jax.jacfwd(make()))(x0)
    assert np.all(np.abs(np.asarray(rev)) > 0), rev
    check_against_finite_differences(jax.jit(make()), {"grad": rev, "jacfwd": fwd}, names, x0, rel_step)


@pytest.mark.slow
@pytest.mark.parametrize("model_name, names, base, x0, dt, t_end, rel_step", CASES,
                         ids=["protrusive", "brownian", "discrete"])
def test_trajectory_gradients_match_finite_differences(model_name, names, base, x0, dt, t_end, rel_step):
    loss = jax.jit(make_loss(model_name, names, base, dt, t_end))
    x0 = jnp.asarray(x0)
    rev = jax.jit(jax.grad(make_loss(model_name, names, base, dt, t_end)))(x0)
    fwd = jax.jit(jax.jacfwd(make_loss(model_name, names, base, dt, t_end)))(x0)
    check_against_finite_differences(loss, {"grad": rev, "jacfwd": fwd}, names, x0, rel_step)
