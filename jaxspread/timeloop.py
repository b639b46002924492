"""The time loop: `simulate(params, model, t_save)` → `Trajectory` (DESIGN.md §2–3).

One step (pure, fixed array shapes):
1. geometry of the free surface (curvatures, normals, arc length, areas);
2. laws: tension τ(A_cell) (Eq 1), protrusion strength (Eq 11, latched A_c,trans, Eq 13 decay);
3. traction on the free surface: cortex (Eq 7) + protrusion (Eq 8) + adhesion (Eq 6) (Eq 4);
4. Stokes solve with no slip on the contact disk (Eqs 2–3, 9) → free-surface velocity, by the
   `Config.step` strategy (`stepping`: linearly implicit by default, the traction linearized
   about the current shape);
5. advection of the free-surface nodes by that velocity (Eq 20);
6. contact rule (continuum crossing or discrete bonds) → new contact line, re-anchoring and
   redistribution of the nodes along the advected curve;
7. volume correction by a uniform normal shift with closed-form amplitude (size reported).

Time steps are adaptive and fit a fixed-length `lax.scan`: each step takes Δt = min(the step
strategy's limit (a Courant number on the local node spacing; for `Explicit` also the capillary
stability limit), Δt_max, t_end − t), computed from the state and excluded from differentiation
(the time grid carries no gradient). The steps do not depend on the save times (only the last one lands on the final save
time t_end): the trajectory is the same whatever times one asks for, and its value at a save
time is the shape linearly interpolated between the two steps around it (first order, like the
Euler step), and areas, volume and tension are those of that shape. A step that fails (non-finite values, an
invalid contour) is rejected and retried at a quarter of its size, up to four times in a row; once
t_end is reached (or a step fails for good) the remaining steps of the scan are no-ops (`lax.cond`). The scan length `max_steps`
is a budget: if it runs out before the end, the trajectory says so in its status. The step is
wrapped in `jax.checkpoint`, so reverse mode stores only the small state per step.
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import geometry as geo
from . import laws
from . import stresses
from .adhesion import adhesion_stress
from .params import Params, validate
from .stepping import Explicit, SemiImplicit
from .stokes import SubstrateBoundary

STATUS_MESSAGES = {
    0: "ok",
    1: "non-finite values in a step",
    2: "invalid contour (node left the half-plane or crossed far below the substrate)",
    3: "step budget (max_steps) exhausted before the last save time",
    4: "bonds reached the edge of the discrete contact rule's ring window (raise DiscreteContact.window)",
}


class Config(eqx.Module):
    """Numerical settings (static).

    - `n_free`, `n_disk`: elements on the free surface and on the contact disk.
    - `stretch`: node grading toward the contact line (`spectral.AxisBasis`; 0: Chebyshev).
    - `step`: the time-step strategy (`stepping.SemiImplicit()`, or `stepping.Explicit()` for
      comparison); it owns its Courant number.
    - `dt_max`: largest step (s).
    - `contact_advance`: largest advance of the contact radius in one step, relative to it (at
      the previous step's rate): the tension and protrusion laws are evaluated at the start of a
      step, and the early, fast relative growth of a small contact is where that lag errs most.
    - `max_steps`: length of the scan (step budget); None sizes it from the last save time
      (`step_budget`), and `simulate` retries once with twice the budget if it runs out.
    - `progress`: print the simulated time every `progress` steps (0: silent).
    - `checkpoint`: rematerialize each step in reverse mode (`jax.checkpoint`): reverse-mode
      memory then holds one small state per step instead of every intermediate of every step.

    The defaults are chosen by `benchmarks/trajectory_convergence.py` (README, "Convergence").
    """

    n_free: int = eqx.field(static=True, default=24)
    n_disk: int = eqx.field(static=True, default=12)
    stretch: float = eqx.field(static=True, default=0.0)
    step: eqx.Module = eqx.field(static=True, default=SemiImplicit())
    dt_max: float = eqx.field(static=True, default=1.0)
    contact_advance: float = eqx.field(static=True, default=0.02)
    max_steps: int | None = eqx.field(static=True, default=None)
    progress: int = eqx.field(static=True, default=0)
    checkpoint: bool = eqx.field(static=True, default=True)

    def budget(self, t_end):
        """The scan length for a run to `t_end` (s): `max_steps`, or `step_budget` if None."""
        if self.max_steps is not None:
            return int(self.max_steps)
        return step_budget(self, t_end)


# Steps a run needs beyond t_end/Δt_max, per unit of 1/Courant (fast early spreading), at 24
# free-surface elements; the Courant-limited steps grow in proportion to the element count
# (measured: 198 at 12 elements, 440 at 24, discrete model, 190–200 s, Courant 0.15).
_COURANT_STEPS = 60.0
_COURANT_ELEMENTS = 24
_DEFAULT_T_END = 600.0  # budget of a simulator built without a known end time


def step_budget(config, t_end):
    """Scan length for a run to `t_end` (s): t_end/Δt_max plus the Courant-limited steps, × 1.25.

    The Courant-limited steps (the fast early spreading) are 60/Courant at 24 free-surface
    elements, in proportion to `n_free`.

    Under `vmap` and in reverse mode every step of the scan is paid for, so the budget is sized
    to need rather than generously; `simulate` and `simulate_batch` retry once with twice it.
    """
    courant = getattr(config.step, "courant", 0.1)
    need = float(t_end) / config.dt_max + _COURANT_STEPS / courant * config.n_free / _COURANT_ELEMENTS
    if isinstance(config.step, Explicit):
        need *= 3.0  # the capillary limit, not accuracy, sets the explicit step
    return int(np.ceil(1.25 * need)) + 8


class State(eqx.Module):
    """Dynamic state of one spreading cell."""

    t: jax.Array
    r: jax.Array  # free-surface nodes, pole first, contact line last (µm)
    z: jax.Array
    memory: object  # contact-rule memory (bond weights of the discrete sites)
    area_trans: jax.Array  # latched A_c,trans (µm²)
    activity: jax.Array  # protrusion clocks of Eq 13, one per bond site (transient models)
    status: jax.Array
    fail_time: jax.Array
    steps: jax.Array
    fraction: jax.Array  # of the strategy's step size: < 1 after a rejected step
    advance_rate: jax.Array  # dR_c/dt of the last accepted step (µm/s, no gradient)


# A step that fails (non-finite values or an invalid contour) is retried with a quarter of its
# size, and the fraction grows back by 2× per accepted step; the run fails below this fraction.
_MIN_FRACTION = 4.0**-4


class Trajectory(eqx.Module):
    """A spreading trajectory at the save times (interface units: µm, s, Pa, mN/m).

    `protrusion` is the applied protrusion stress amplitude at the leading edge (Pa);
    `bound_sites` the (soft) number of bound rings (discrete model; 0 otherwise);
    `r`, `z` the free-surface shapes (pole first); `status` 0 if the run reached every save
    time (see `message`), with `fail_time` the time it stopped otherwise; `steps` the number of
    time steps taken (rejected and retried ones included); `volume_correction` the largest
    relative volume correction in one step.
    """

    t: jax.Array
    contact_area: jax.Array
    contact_radius: jax.Array
    cell_area: jax.Array
    volume: jax.Array
    tension: jax.Array
    protrusion: jax.Array
    bound_sites: jax.Array
    r: jax.Array
    z: jax.Array
    status: jax.Array
    fail_time: jax.Array
    steps: jax.Array
    volume_correction: jax.Array

    def message(self):
        """Human-readable status (concrete trajectories only)."""
        code = int(np.max(np.asarray(self.status)))
        text = STATUS_MESSAGES.get(code, f"status {code}")
        if code:
            text += f" (at t = {float(np.min(np.asarray(self.fail_time))):.3f} s)"
        return text


@functools.lru_cache(maxsize=None)
def _boundary(n_free, n_disk, stretch):
    return SubstrateBoundary(n_free, n_disk, stretch=stretch)


def resting_cell(seg, params):
    """Initial free surface: the resting sphere of volume V0 touching the substrate at R_c0.

    The sphere's radius is adjusted (fixed-count Newton, traceable) so that the cap that
    remains above the contact disk has the resting volume πd0³/6.
    """
    rc = params.contact_radius0
    v0 = jnp.pi * params.d0**3 / 6.0
    a = 0.5 * params.d0
    for _ in range(8):
        h = a + jnp.sqrt(a * a - rc * rc)
        v = jnp.pi * h * h * (3 * a - h) / 3
        a = a - (v - v0) / (4 * jnp.pi * a * a)
    return geo.cap_nodes(seg.basis, a, rc)


def _diagnostics(seg, r, z, params):
    """Areas (µm²), volume (µm³), area ratio and tension (mN/m) of a free surface."""
    r_c = r[-1]
    free_area = geo.surface_area(seg, r, z)
    cell_area = free_area + jnp.pi * r_c**2  # A_cell includes the contact disk (MODEL.md)
    ratio = cell_area / (jnp.pi * params.d0**2)
    return {
        "contact_area": jnp.pi * r_c**2,
        "free_area": free_area,
        "cell_area": cell_area,
        "volume": geo.volume_under(seg, r, z),
        "ratio": ratio,
        "tension": laws.tension(ratio),
    }


def _tractions(model, seg, params, tension, amplitude, contact_radius):
    """The free-surface traction of Eq 4 as (spectral, local) functions of the nodes (Pa).

    `spectral`: cortex (Eq 7) + protrusion (Eq 8), which depend on the whole curve; `local`:
    continuum adhesion (Eq 6) at each node, or None. τ, the protrusion amplitude and the contact
    radius are held fixed (their values at the start of the step).
    """

    def spectral(r, z):
        km, ka = geo.curvatures(seg, r, z)
        nr, nz = geo.node_normals(seg, r, z)
        fr, fz = stresses.cortex_stress(tension, km, ka, nr, nz)
        if model.protrusion:
            s = geo.arc_length(seg, r, z)
            pr, pz = stresses.protrusion_stress(amplitude, s, s[-1], params.s0, nr, nz)
            fr, fz = fr + pr, fz + pz
        return fr, fz

    def local(r, z):
        return adhesion_stress(r, z, contact_radius, params.rho_l, params.sigma_o, params.D0)

    return spectral, (local if model.adhesion else None)


def _amplitude(model, params, diag, area_trans, activity):
    """Applied protrusion amplitude σ_prot,max·P (Eq 11), × activity if transient (Eq 13)."""
    if not model.protrusion:
        return jnp.zeros(())
    fraction = laws.protrusion_fraction(
        diag["ratio"], diag["contact_area"], area_trans, lower_reference_area=params.A_trans_ref,
        saturation_area=params.A_trans_dA,
    )
    amp = params.sigma_prot_max * fraction
    return amp * jnp.max(activity) if model.transient else amp


def make_simulator(model, config=Config(), t_end=None):
    """A pure function `run(params, t_save) -> Trajectory` (jit/vmap/grad-able, not validated).

    `t_save` must be sorted, with t_save[0] ≥ 0; shapes are saved at each of them. `t_end` (s),
    the last save time the simulator will be asked for, sizes the step budget when
    `config.max_steps` is None (default: a budget for 600 s).
    """
    max_steps = config.budget(_DEFAULT_T_END if t_end is None else t_end)
    boundary = _boundary(config.n_free, config.n_disk, config.stretch)
    seg = boundary.segments[0]

    def init(params, r, z):
        memory = model.contact.init(params, r[-1])
        diag = _diagnostics(seg, r, z, params)
        zero = jnp.zeros(())
        # Protrusion clocks (Eq 13): one per bond site, the initially bound ones just reset.
        activity = jnp.asarray(memory, float) if model.transient else jnp.ones(())
        return State(zero, r, z, memory, diag["contact_area"], activity, jnp.zeros((), int), zero,
                     jnp.zeros((), int), jnp.ones(()), zero)

    def advance(state, params, t_end):
        r, z = state.r, state.z
        diag = _diagnostics(seg, r, z, params)
        amplitude = _amplitude(model, params, diag, state.area_trans, state.activity)
        spectral, local = _tractions(model, seg, params, diag["tension"], amplitude, r[-1])
        tau = stresses.MN_PER_M_PER_UM_IN_PA * diag["tension"]
        # The laws (Eqs 1, 11) are evaluated at the start of the step: the contact radius may
        # advance by at most `contact_advance` of itself per step (at the last step's rate).
        dt_contact = config.contact_advance * r[-1] / jnp.maximum(state.advance_rate, 1e-300)
        dt_limit = jax.lax.stop_gradient(jnp.minimum(jnp.minimum(config.dt_max, dt_contact), t_end - state.t))
        dt, (ur, uz) = config.step.velocity(boundary, r, z, spectral, local, params.mu, tau, dt_limit,
                                            state.fraction)

        r1 = (r + dt * ur).at[0].set(0.0)
        z1 = (z + dt * uz).at[-1].set(0.0)
        theta_c, r_c, memory, rule_ok = model.contact.update(seg, (r, z), r1, z1, state.memory, params, diag["tension"], diag["cell_area"])
        r2, z2 = geo.redistribute(seg, r1, z1, end_theta=theta_c)
        r2, z2 = r2.at[-1].set(r_c), z2.at[-1].set(0.0)

        # Volume correction: uniform normal shift δ = (V0 − V)/A_free of all but the contact line.
        new = _diagnostics(seg, r2, z2, params)
        delta = (params.volume0 - new["volume"]) / new["free_area"]
        nr, nz = geo.node_normals(seg, r2, z2)
        keep = jnp.arange(r.shape[0]) < r.shape[0] - 1
        r3 = jnp.where(keep, r2 + delta * nr, r2).at[0].set(0.0)
        z3 = jnp.where(keep, z2 + delta * nz, z2)
        new = _diagnostics(seg, r3, z3, params)

        area_trans = laws.latch_transition_area(
            state.area_trans, new["contact_area"], 0.5 * (diag["ratio"] + new["ratio"]), diag["contact_area"]
        )
        activity = state.activity
        if model.transient:
            activity = laws.protrusion_activity(activity, memory - state.memory, dt, params.t0)

        t = state.t + dt
        finite = jnp.all(jnp.isfinite(r3)) & jnp.all(jnp.isfinite(z3)) & jnp.isfinite(dt)
        valid = (jnp.min(r3[1:]) > 0.0) & (jnp.min(z3) > -0.05) & (dt > 0)
        status = jnp.where(finite, jnp.where(valid, jnp.where(rule_ok, 0, 4), 2), 1)
        ok = status == 0
        retry = ((status == 1) | (status == 2)) & (state.fraction > _MIN_FRACTION)
        rate = jax.lax.stop_gradient((r3[-1] - r[-1]) / jnp.where(dt > 0, dt, 1.0))
        new_state = State(t, r3, z3, memory, area_trans, activity, jnp.zeros((), int), t, state.steps + 1,
                          jnp.minimum(2.0 * state.fraction, 1.0), rate)
        failed = eqx.tree_at(lambda s_: (s_.status, s_.fail_time, s_.steps, s_.fraction), state,
                             (jnp.where(retry, 0, status), state.t, state.steps + 1, 0.25 * state.fraction))
        out = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new_state, failed)
        return out, {"amplitude": amplitude, "correction": jnp.where(ok, jnp.abs(delta) * new["free_area"] / params.volume0, 0.0)}

    def record(state, params, extra):
        bound = model.contact.bound_count(state.memory, params) if hasattr(model.contact, "bound_count") else jnp.zeros(())
        return {"t": state.t, "r": state.r, "z": state.z, "protrusion": extra["amplitude"], "bound_sites": bound,
                "correction": extra["correction"]}

    def run(params, t_save):
        t_save = jnp.asarray(t_save, dtype=float)
        t_end = t_save[-1]
        r0, z0 = resting_cell(seg, params)
        state = init(params, r0, z0)
        diag0 = _diagnostics(seg, r0, z0, params)
        amp0 = _amplitude(model, params, diag0, state.area_trans, state.activity)
        first = record(state, params, {"amplitude": amp0, "correction": jnp.zeros(())})

        def body(state, _):
            active = (state.status == 0) & (state.t < t_end)
            state, extra = jax.lax.cond(
                active,
                lambda s_: advance(s_, params, t_end),
                lambda s_: (s_, {"amplitude": jnp.zeros(()), "correction": jnp.zeros(())}),
                state,
            )
            if config.progress:
                # The filter runs in Python: under vmap a `lax.cond` here would fire every step.
                jax.debug.callback(
                    functools.partial(_print_progress, config.progress),
                    state.t, jnp.pi * state.r[-1] ** 2, state.steps, active,
                )
            return state, record(state, params, extra)

        step = jax.checkpoint(body) if config.checkpoint else body
        final, ys = jax.lax.scan(step, state, None, length=max_steps)
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, ys)
        pick, reached = _interpolate(ys, t_save)
        status = jnp.where((final.status == 0) & ~reached[-1], 3, final.status)
        fail_time = jnp.where(status == 3, final.t, final.fail_time)
        # Save times never reached (failed or exhausted run) hold NaN.
        pick = {k: jnp.where(jnp.reshape(reached, (-1,) + (1,) * (v.ndim - 1)), v, jnp.nan) for k, v in pick.items()}
        diag = jax.vmap(lambda r, z: _diagnostics(seg, r, z, params))(pick["r"], pick["z"])
        return Trajectory(
            jnp.where(reached, t_save, jnp.nan), diag["contact_area"], pick["r"][:, -1], diag["cell_area"], diag["volume"],
            diag["tension"], pick["protrusion"], pick["bound_sites"], pick["r"], pick["z"],
            status, fail_time, final.steps, jnp.max(ys["correction"]),
        )

    return run


def _interpolate(ys, t_save):
    """The recorded step states `ys` (times ys["t"], non-decreasing) linearly interpolated at `t_save`.

    Returns ({field: values at t_save}, reached): `reached[k]` says whether the steps got to t_save[k].
    The interpolation weights depend on the (gradient-free) time grid only.
    """
    t = ys["t"]
    # t[j] < t_save ≤ t[j + 1]: the step that reaches a save time first (not the no-op steps after it).
    j = jnp.clip(jnp.searchsorted(t, t_save, side="left") - 1, 0, t.shape[0] - 2)
    gap = t[j + 1] - t[j]
    safe = jnp.where(gap > 0, gap, 1.0)
    w = jax.lax.stop_gradient(jnp.where(gap > 0, jnp.clip((t_save - t[j]) / safe, 0.0, 1.0), 0.0))
    reached = t_save <= t[-1] * (1.0 + 1e-12) + 1e-12

    def at(v):
        wv = jnp.reshape(w, (-1,) + (1,) * (v.ndim - 1))
        return (1.0 - wv) * v[j] + wv * v[j + 1]

    return {k: at(v) for k, v in ys.items() if k not in ("t", "correction")}, reached


def _print_progress(every, t, area, steps, active):
    t, area, steps, active = (np.atleast_1d(np.asarray(x)) for x in (t, area, steps, active))
    show = active & (steps % every == 0)
    if np.any(show):
        i = np.flatnonzero(show)
        text = "  ".join(f"t = {t[k]:8.2f} s  A_c = {area[k]:8.2f} µm²" for k in i[:4])
        more = f"  (+{i.size - 4} more)" if i.size > 4 else ""
        print(f"  step {int(steps[i[0]]):6d}: {text}{more}", flush=True)


@eqx.filter_jit
def _run(params, model, t_save, config, t_end):
    return make_simulator(model, config, t_end)(params, t_save)


def simulate(params: Params, model, t_save, config: Config = Config()):
    """Simulate one spreading trajectory and return it at the times `t_save` (s).

    **Arguments:** `params` (`Params`, interface units µm, s, Pa, mN/m); `model` (`models.Model`);
    `t_save`: strictly increasing save times ≥ 0 (s); `config`: numerical settings (`Config`).

    Validates the parameters and save times first (clear errors before compiling), then runs
    the jit-compiled `lax.scan` (compiled once per model, configuration and step budget). With
    `config.max_steps` None the budget is sized from the last save time, and a run that exhausts
    it is repeated once with twice the budget. For batches, see `simulate_batch`.

    **Returns:** a `Trajectory` (see its docstring for every field and unit).
    """
    validate(params)
    t_save = jnp.asarray(check_save_times(t_save))
    t_end = float(t_save[-1])
    traj = _run(params, model, t_save, config, t_end)
    if config.max_steps is None and int(traj.status) == 3:
        retry = dataclasses.replace(config, max_steps=2 * config.budget(t_end))
        traj = _run(params, model, t_save, retry, t_end)
    return traj


def check_save_times(t_save):
    """`t_save` as a float array, or a `ValueError` saying what is wrong with it."""
    t_save = np.asarray(t_save, dtype=float)
    if t_save.ndim != 1 or t_save.size == 0 or not np.all(np.isfinite(t_save)):
        raise ValueError("t_save must be a non-empty 1-D array of finite times (s)")
    if t_save[0] < 0 or np.any(np.diff(t_save) <= 0):
        raise ValueError("t_save must be non-negative and strictly increasing")
    return t_save
