"""The time loop of one cell: `Stepper` (one step, pure) and `make_simulator` (a `lax.scan`).

One step (pure, fixed array shapes):
1. geometry of the free surface (curvatures, normals, arc length, areas);
2. laws: tension τ(A_cell) (Eq 1), protrusion amplitude (Eq 11 with the latched A_c,trans, times
   the contact rule's Eq 13 activity);
3. traction on the free surface: the model's stresses, e.g. cortex (Eq 7) + protrusion (Eq 8) +
   adhesion (Eq 6) (Eq 4);
4. Stokes solve with no slip on the contact disk (Eqs 2–3, 9) → free-surface velocity, by the
   `Config.step` strategy (`stepping`: linearly implicit by default);
5. advection of the free-surface nodes by that velocity (Eq 20), by its normal part only next to the
   contact line (`contact_advection`);
6. the model's contact rule → new contact line, re-anchoring and redistribution of the nodes;
7. volume correction by a uniform normal shift with closed-form amplitude (size reported).

Time steps are adaptive: Δt = min(the step strategy's limit (a Courant number on the local node
spacing; for `Explicit` also the capillary limit), Δt_max, the contact-advance limit,
t_end − t), computed from the state and excluded from differentiation (the time grid carries no
gradient). The steps do not depend on the save times (only the last one lands on t_end): the
value at a save time is the shape linearly interpolated between the two steps around it, and
areas, volume and tension are those of that shape. A step that fails (non-finite values, an
invalid contour) is rejected and retried at a quarter of its size, up to four times in a row;
once t_end is reached (or a step fails for good) further steps are no-ops (`lax.cond`).
"""

import enum
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..numerics import geometry as geo
from ..physics import laws
from ..physics import stresses
from .batch import split_over_devices
from ..physics.models import Frozen
from ..numerics.stepping import Explicit, SemiImplicit
from ..numerics.stokes import SubstrateBoundary


class Status(enum.IntEnum):
    """How a run ended (`Trajectory.status`); `Status(code).message` explains it."""

    OK = 0
    NONFINITE = 1
    INVALID_CONTOUR = 2
    MAX_STEPS = 3
    RING_WINDOW = 4
    INTERRUPTED = 5

    @property
    def message(self):
        return _MESSAGES[self]


_MESSAGES = {
    Status.OK: "ok",
    Status.NONFINITE: "non-finite values in a step, even at 1/256 of its size",
    Status.INVALID_CONTOUR: "invalid contour (a node crossed the symmetry axis or sank below the substrate), "
                            "even at 1/256 of the step",
    Status.MAX_STEPS: "the step budget ran out before the last save time",
    Status.RING_WINDOW: "bonds reached the edge of the discrete contact rule's ring window "
                        "(DiscreteContact.window)",
    Status.INTERRUPTED: "interrupted",
}


class Defect(enum.IntEnum):
    """Which check a rejected step failed (`Trajectory.fail_check`), at node `Trajectory.fail_node`
    with the value `Trajectory.fail_value`; `Defect(code).describe(node, n, value)` says it in words."""

    NONE = 0
    NONFINITE = 1  # a non-finite coordinate (value: NaN)
    STEP = 2  # a non-finite or non-positive time step (value: Δt, s)
    AXIS = 3  # r ≤ 0 away from the pole: the contour crossed the symmetry axis (value: r, µm)
    SUBSTRATE = 4  # z below −`SUBSTRATE_DEPTH`: the surface sank into the substrate (value: z, µm)

    def describe(self, node, n_nodes, value):
        """In words, e.g. 'node 5 of the free surface's 0…8 (pole to contact line) at z = -0.064 µm,
        below the substrate (limit -0.05 µm)'."""
        if self is Defect.NONE:
            return ""
        if self is Defect.STEP:
            return f"the time step was {value:.3g} s"
        place = f"node {node} of the free surface's 0…{n_nodes - 1} (pole to contact line)"
        if self is Defect.NONFINITE:
            return f"{place} is not finite"
        if self is Defect.AXIS:
            return f"{place} at r = {value:.3g} µm, across the symmetry axis"
        return f"{place} at z = {value:.3g} µm, below the substrate (limit -{SUBSTRATE_DEPTH:g} µm)"


# A node may dip this far below the substrate z = 0 (µm) within a step before the contour is
# invalid: the contact rule takes nodes at z ≤ 0 into the contact, so small dips are its input.
SUBSTRATE_DEPTH = 0.05


def contour_defect(r, z, dt):
    """The first check a proposed step fails, as (`Defect` code, node, value) arrays (no gradient).

    Checked in this order: every coordinate finite, Δt finite and positive, r > 0 away from the
    pole, z ≥ −`SUBSTRATE_DEPTH`. The node is the first non-finite one, else the one furthest
    across the axis or below the substrate; −1 for none or for the step.
    """
    r, z, dt = jax.lax.stop_gradient((r, z, dt))
    nodes = jnp.arange(r.shape[0])
    nonfinite = ~(jnp.isfinite(r) & jnp.isfinite(z))
    r_off = jnp.where(nodes > 0, jnp.where(nonfinite, jnp.inf, r), jnp.inf)
    z_off = jnp.where(nonfinite, jnp.inf, z)
    cases = [  # (failed, code, node, value), in order of precedence
        (jnp.any(nonfinite), Defect.NONFINITE, jnp.argmax(nonfinite), jnp.nan),
        (~(jnp.isfinite(dt) & (dt > 0)), Defect.STEP, -1, dt),
        (jnp.min(r_off) <= 0.0, Defect.AXIS, jnp.argmin(r_off), jnp.min(r_off)),
        (jnp.min(z_off) < -SUBSTRATE_DEPTH, Defect.SUBSTRATE, jnp.argmin(z_off), jnp.min(z_off)),
    ]
    code, node, value = jnp.asarray(int(Defect.NONE)), jnp.asarray(-1), jnp.asarray(0.0, dtype=r.dtype)
    for failed, c, k, v in reversed(cases):
        code = jnp.where(failed, int(c), code)
        node = jnp.where(failed, k, node)
        value = jnp.where(failed, v, value)
    return code, node, value


# Bounds that keep a run within reach: the dense boundary-integral system grows as (elements)²,
# and the step count as t_end/Δt_max.
MAX_ELEMENTS = 128
MAX_RUN_STEPS = 1_000_000


def require_float64():
    """A `RuntimeError` unless float64 is enabled (the simulator is validated in float64 only)."""
    if not jax.config.jax_enable_x64:
        raise RuntimeError(
            "jaxspread needs float64: call jax.config.update('jax_enable_x64', True) at the start "
            "of your program (before creating arrays)"
        )


class Config(eqx.Module):
    """Numerical settings (static).

    - `n_free`, `n_disk`: elements on the free surface and on the contact disk (≤ 128 each).
    - `stretch`: node grading toward the contact line (`spectral.AxisBasis`; 0: Chebyshev).
    - `step`: the time-step strategy (`stepping.SemiImplicit()`, or `stepping.Explicit()` for
      comparison); it owns its Courant number.
    - `dt_max`: largest step (s).
    - `contact_advance`: largest advance of the contact radius in one step, relative to it (at
      the previous step's rate): the tension and protrusion laws are evaluated at the start of a
      step, and the early, fast relative growth of a small contact is where that lag errs most.
    - `max_steps`: the step budget. A traced simulator (`make_simulator`) is a `lax.scan` of
      this length; None sizes it from the last save time (`step_budget`). `simulate` runs in
      chunks until the end and stops at `max_steps` (None: 8 × `step_budget`).
    - `progress`: `simulate` prints the simulated time about every `progress` steps (0: silent).
    - `checkpoint`: rematerialize each step in reverse mode (`jax.checkpoint`): reverse-mode
      memory then holds one small state per step instead of every intermediate of every step.

    The defaults are chosen by `benchmarks/trajectory_convergence.py` (docs/validation.md).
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

    def __check_init__(self):
        for name, lower in (("n_free", 4), ("n_disk", 2)):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and lower <= value <= MAX_ELEMENTS):
                raise ValueError(f"Config.{name} = {value!r}: choose an integer from {lower} to {MAX_ELEMENTS}")
        if not (np.isfinite(self.dt_max) and self.dt_max > 0):
            raise ValueError(f"Config.dt_max = {self.dt_max!r} s must be finite and > 0")
        if not (np.isfinite(self.contact_advance) and self.contact_advance > 0):
            raise ValueError(f"Config.contact_advance = {self.contact_advance!r} must be finite and > 0")
        if self.max_steps is not None and not (isinstance(self.max_steps, (int, np.integer))
                                               and 1 <= self.max_steps <= MAX_RUN_STEPS):
            raise ValueError(f"Config.max_steps = {self.max_steps!r}: None or an integer from 1 to {MAX_RUN_STEPS}")
        if not (isinstance(self.progress, (int, np.integer)) and self.progress >= 0):
            raise ValueError(f"Config.progress = {self.progress!r} must be an integer ≥ 0")

    def budget(self, t_end):
        """The scan length for a run to `t_end` (s): `max_steps`, or `step_budget` if None."""
        if self.max_steps is not None:
            return int(self.max_steps)
        return step_budget(self, t_end)


# Steps a run needs beyond t_end/Δt_max, per unit of 1/Courant (fast early spreading), at 24
# free-surface elements; the Courant-limited steps grow in proportion to the element count.
_COURANT_STEPS = 60.0
_COURANT_ELEMENTS = 24
_DEFAULT_T_END = 600.0  # budget of a simulator built without a known end time


def step_budget(config, t_end):
    """Scan length for a run to `t_end` (s): t_end/Δt_max plus the Courant-limited steps, × 1.25.

    The Courant-limited steps (the fast early spreading) are 60/Courant at 24 free-surface
    elements, in proportion to `n_free`. Under `vmap` and in reverse mode every step of the
    scan is paid for, so the budget is sized to need rather than generously.
    """
    courant = getattr(config.step, "courant", 0.1)
    need = float(t_end) / config.dt_max + _COURANT_STEPS / courant * config.n_free / _COURANT_ELEMENTS
    if isinstance(config.step, Explicit):
        need *= 3.0  # the capillary limit, not accuracy, sets the explicit step
    return budget_from_steps(need)


def budget_from_steps(steps):
    """The scan length for runs like one that took `steps` steps: 1.25 × steps + 8."""
    return int(np.ceil(1.25 * float(steps))) + 8


class State(eqx.Module):
    """Dynamic state of one spreading cell."""

    t: jax.Array
    r: jax.Array  # free-surface nodes, pole first, contact line last (µm)
    z: jax.Array
    memory: object  # the contact rule's memory (bonds and protrusion clocks of the discrete sites)
    area_trans: jax.Array  # latched A_c,trans (µm², Eq 11)
    status: jax.Array
    fail_time: jax.Array
    steps: jax.Array
    fraction: jax.Array  # of the strategy's step size: < 1 after a rejected step
    advance_rate: jax.Array  # dR_c/dt of the last accepted step (µm/s, no gradient)
    fail_check: jax.Array  # `contour_defect` of the last rejected step: code, node, value
    fail_node: jax.Array
    fail_value: jax.Array


# A step that fails (non-finite values or an invalid contour) is retried with a quarter of its
# size, and the fraction grows back by 2× per accepted step; the run fails below this fraction.
_MIN_FRACTION = 4.0**-4


class Trajectory(eqx.Module):
    """A spreading trajectory at the save times (interface units: µm, s, Pa, mN/m).

    **Fields** (a batched run adds a leading batch axis to each):
    - `t` (s): the save times; NaN for those the run did not reach (failed or interrupted),
      and so are all fields there.
    - `contact_area` (µm²), `contact_radius` (µm), `cell_area` A_cell (µm², the contact disk
      included), `volume` (µm³), `tension` τ (mN/m, Eq 1); the property `cell_height` (µm).
    - `protrusion`: the applied protrusion stress at the leading edge (Pa, Eqs 11, 13).
    - `bound_sites`: the (soft) number of bound rings (discrete models; 0 otherwise).
    - `transition_area`: A_c,trans (µm², Eq 11), the contact area latched when A_cell reached
      1.26 A_cell,0 (the last contact area if it never did); per run.
    - `r`, `z` (µm): the free-surface nodes at each save time, pole first.
    - `status`: a `Status` code (0: reached every save time), `fail_time` (s) where it stopped
      otherwise; for `NONFINITE` and `INVALID_CONTOUR`, what failed in the last try of the step:
      `fail_check` (a `Defect` code), `fail_node` (the node, pole 0) and `fail_value` (the
      offending coordinate, µm, or for `Defect.STEP` the step, s); `steps`: time steps taken (rejected and retried ones included);
      `volume_correction`: the largest relative volume correction of one step.
    """

    t: jax.Array
    contact_area: jax.Array
    contact_radius: jax.Array
    cell_area: jax.Array
    volume: jax.Array
    tension: jax.Array
    protrusion: jax.Array
    bound_sites: jax.Array
    transition_area: jax.Array
    r: jax.Array
    z: jax.Array
    status: jax.Array
    fail_time: jax.Array
    fail_check: jax.Array
    fail_node: jax.Array
    fail_value: jax.Array
    steps: jax.Array
    volume_correction: jax.Array

    @property
    def cell_height(self):
        """The cell's height (µm): its highest free-surface point above the substrate z = 0."""
        return jnp.max(self.z, axis=-1)

    def message(self):
        """The status in words, with the time of failure and, for a failed step, the quantity and
        node that failed (concrete trajectories; of a batch, the first member to fail worst)."""
        codes = np.atleast_1d(np.asarray(self.status))
        code = int(np.max(codes))
        text = Status(code).message
        if code:
            failed = codes == code
            times = np.where(failed, np.atleast_1d(np.asarray(self.fail_time)), np.inf)
            k = int(np.argmin(times))
            text += f" (at t = {times[k]:.3f} s"
            if Status(code) in (Status.NONFINITE, Status.INVALID_CONTOUR):
                what = Defect(int(np.atleast_1d(np.asarray(self.fail_check))[k]))
                n_nodes = np.shape(self.r)[-1]
                detail = what.describe(int(np.atleast_1d(np.asarray(self.fail_node))[k]), n_nodes,
                                       float(np.atleast_1d(np.asarray(self.fail_value))[k]))
                text += f": {detail}" if detail else ""
            text += ")"
            if codes.size > 1:
                text += f" in {int(failed.sum())} of {codes.size} runs"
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
    cell_area = free_area + jnp.pi * r_c**2  # A_cell includes the contact disk (docs/model.md)
    ratio = cell_area / (jnp.pi * params.d0**2)
    return {
        "contact_area": jnp.pi * r_c**2,
        "free_area": free_area,
        "cell_area": cell_area,
        "volume": geo.volume_under(seg, r, z),
        "ratio": ratio,
        "tension": laws.tension(ratio),
    }


# A first pass (finding A_c,trans) runs to the latch of A_c,trans, at most to this time (s) and
# within `step_budget(config, LATCH_HORIZON)` steps, whatever the run's end: so a short run is the
# start of a long one. A cell that has not reached X = 1.31 by then keeps its contact area then.
LATCH_HORIZON = 200.0


# The part of the free surface next to the contact line that is advected by its normal velocity
# (`contact_advection`), as fractions of the curve parameter θ from the contact line (0) to the pole.
NORMAL_ADVECTION = (1.0 / 6.0, 1.0 / 4.0)


def contact_advection(seg):
    """Per node, the weight w ∈ [0, 1] of normal-only advection: x ← x + Δt (u + w ((u·n) n − u)).

    w = 1 for θ ≤ θ_pole/6, falling linearly to 0 at θ_pole/4 (`NORMAL_ADVECTION`; 24 elements:
    the last four free nodes and half of the fifth; 12: the last two); full-velocity advection
    (Eq 20) elsewhere. A fixed fraction of the curve's own parameter, so the region is the same
    part of the curve at every resolution, and constants per node, so the step stays as smooth
    in the parameters as the contact rule allows.

    Why (docs/numerics.md §8): the tangential part of the velocity changes no shape and
    is undone by the redistribution, but next to a nearly vertical foot, where the flow runs down
    the membrane toward the no-slip contact point, it carries the node next to the contact line
    through z = 0 within one Courant step (the Courant rule bounds the normal displacement), and
    the contact rule reads that as advance: an advance set by the step size, a drift and then a
    folded contour at 10⁴ µm⁻². Why not everywhere: normal-only advection of the whole surface
    made the discrete model's curve non-smooth in the parameters.
    """
    theta = np.asarray(seg.basis.theta, dtype=float) / float(seg.basis.theta[0])
    lo, hi = NORMAL_ADVECTION
    w = np.clip((hi - theta) / (hi - lo), 0.0, 1.0)
    w[0] = w[-1] = 0.0  # the pole and the contact point have their own constraints
    return w


class Phase(eqx.Module):
    """Traced limits of one pass of the time loop (traced, so that the passes share one compile).

    `first`: a pass that ends once A_c,trans has frozen; `step_limit`: steps it may take.
    """

    first: jax.Array
    step_limit: jax.Array


def first_pass(config):
    """The `Phase` and end time (s) of a pass that finds A_c,trans (numpy values: concrete anywhere)."""
    return Phase(np.asarray(True), np.asarray(step_budget(config, LATCH_HORIZON))), LATCH_HORIZON


def last_pass(step_limit=MAX_RUN_STEPS + 1):
    """The `Phase` of the pass that makes the trajectory."""
    return Phase(np.asarray(False), np.asarray(step_limit))


class Stepper:
    """The time loop of one model version and configuration, as pure functions of one cell.

    `start(params)` → (state, first record); `body(state, params, t_end)` → (state, record):
    one step, or a no-op once t_end is reached or the run failed (`lax.cond`); `scan` repeats
    it a fixed number of times, `loop` steps while the run goes on (`active`) and keeps the
    final state only; `trajectory` turns the records into a `Trajectory` at the save times. A
    `Phase` adds a step limit and, for the first pass of a model whose Eq 11 needs its own
    A_c,trans (`Model.passes`), an end once A_c,trans has frozen (`laws.latch_closed`); the
    next pass sets `A_trans_ref` to it.
    """

    def __init__(self, model, config):
        self.model, self.config = model, config
        self.boundary = _boundary(config.n_free, config.n_disk, config.stretch)
        self.seg = self.boundary.segments[0]
        self.normal_only = jnp.asarray(contact_advection(self.seg))

    def start(self, params):
        r, z = resting_cell(self.seg, params)
        memory = self.model.contact.init(params, r[-1])
        diag = _diagnostics(self.seg, r, z, params)
        zero = jnp.zeros(())
        none = jnp.zeros((), int)
        state = State(zero, r, z, memory, diag["contact_area"], none, zero, none, jnp.ones(()), zero,
                      none, none - 1, zero)
        amplitude = self.model.amplitude(params, diag["ratio"], diag["contact_area"], state.area_trans, memory)
        return state, self._record(state, params, amplitude, zero)

    def _record(self, state, params, amplitude, correction):
        return {"t": state.t, "r": state.r, "z": state.z, "protrusion": amplitude,
                "bound_sites": self.model.contact.bound_count(state.memory, params), "correction": correction}

    def advance(self, state, params, t_end):
        """One step of the time loop (see the module docstring); a failed step is retried smaller."""
        model, config, seg = self.model, self.config, self.seg
        r, z = state.r, state.z
        diag = _diagnostics(seg, r, z, params)
        amplitude = model.amplitude(params, diag["ratio"], diag["contact_area"], state.area_trans, state.memory)
        spectral, local = model.tractions(seg, params, Frozen(diag["tension"], amplitude, r[-1]))
        tau = stresses.MN_PER_M_PER_UM_IN_PA * diag["tension"]
        # The laws (Eqs 1, 11) are evaluated at the start of the step: the contact radius may
        # advance by at most `contact_advance` of itself per step (at the last step's rate).
        dt_contact = config.contact_advance * r[-1] / jnp.maximum(state.advance_rate, 1e-300)
        dt_limit = jax.lax.stop_gradient(jnp.minimum(jnp.minimum(config.dt_max, dt_contact), t_end - state.t))
        dt, (ur, uz) = config.step.velocity(self.boundary, r, z, spectral, local, params.mu, tau, dt_limit,
                                            state.fraction)

        # Near the contact line the nodes move with the normal velocity only (`contact_advection`).
        nr0, nz0 = geo.node_normals(seg, r, z)
        w = self.normal_only
        un = ur * nr0 + uz * nz0
        r1 = (r + dt * (ur + w * (un * nr0 - ur))).at[0].set(0.0)
        z1 = (z + dt * (uz + w * (un * nz0 - uz))).at[-1].set(0.0)
        theta_c, r_c, memory, rule_ok = model.contact.update(seg, (r, z), (r1, z1), state.memory, params, diag, dt)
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
        t = state.t + dt
        defect, node, value = contour_defect(r3, z3, dt)
        nonfinite = (defect == Defect.NONFINITE) | ((defect == Defect.STEP) & ~jnp.isfinite(dt))
        status = jnp.where(defect == Defect.NONE, jnp.where(rule_ok, Status.OK, Status.RING_WINDOW),
                           jnp.where(nonfinite, Status.NONFINITE, Status.INVALID_CONTOUR))
        ok = status == Status.OK
        retry = (defect != Defect.NONE) & (state.fraction > _MIN_FRACTION)
        rate = jax.lax.stop_gradient((r3[-1] - r[-1]) / jnp.where(dt > 0, dt, 1.0))
        new_state = State(t, r3, z3, memory, area_trans, jnp.zeros((), int), t, state.steps + 1,
                          jnp.minimum(2.0 * state.fraction, 1.0), rate, state.fail_check, state.fail_node,
                          state.fail_value)
        failed = eqx.tree_at(
            lambda s_: (s_.status, s_.fail_time, s_.steps, s_.fraction, s_.fail_check, s_.fail_node, s_.fail_value),
            state, (jnp.where(retry, 0, status), state.t, state.steps + 1, 0.25 * state.fraction, defect, node,
                    value.astype(state.fail_value.dtype)))
        out = jax.tree_util.tree_map(lambda a, b: jnp.where(ok, a, b), new_state, failed)
        correction = jnp.where(ok, jnp.abs(delta) * new["free_area"] / params.volume0, 0.0)
        return out, self._record(out, params, amplitude, correction)

    def active(self, state, params, t_end, phase=None):
        """Whether the run goes on: no failure, t < t_end and, for a `Phase`, its limits."""
        running = (state.status == Status.OK) & (state.t < t_end)
        if phase is None:
            return running
        latched = laws.latch_closed(_diagnostics(self.seg, state.r, state.z, params)["ratio"])
        return running & (state.steps < phase.step_limit) & ~(phase.first & latched)

    def body(self, state, params, t_end, phase=None):
        def idle(s_):
            return s_, self._record(s_, params, jnp.zeros(()), jnp.zeros(()))

        return jax.lax.cond(self.active(state, params, t_end, phase),
                            lambda s_: self.advance(s_, params, t_end), idle, state)

    def scan(self, state, params, t_end, length, phase=None):
        """`length` steps (`lax.scan`, each step rematerialized in reverse mode if configured)."""

        def step(state, _):
            return self.body(state, params, t_end, phase)

        return jax.lax.scan(jax.checkpoint(step) if self.config.checkpoint else step, state, None, length=length)

    def loop(self, state, params, t_end, phase=None):
        """The final state of the steps from `state` while `active` (`lax.while_loop`, no records).

        Under `vmap` it steps until every member is done (a member that is done keeps its state).
        Reverse mode cannot go through it: give it inputs without tangents (`stop_gradient`).
        """
        return jax.lax.while_loop(lambda s_: self.active(s_, params, t_end, phase),
                                  lambda s_: self.advance(s_, params, t_end)[0], state)

    def sweep(self, state, first, params, t_save, max_steps):
        """The steps from `state` while the run goes on, at most until `state.steps` = `max_steps`
        (`lax.while_loop`), each save time filled in as a step passes it.

        Returns (final state, values at `t_save`, reached, largest volume correction), the values
        interpolated between the two steps around each save time as `interpolate` does. It stops
        when the run ends, where a `scan` pays its whole budget (under `vmap`: when every member
        has ended), and keeps no per-step records. Forward mode (`jax.jvp`, `jax.jacfwd`) goes
        through it; reverse mode cannot (use `scan`).
        """
        t_end = t_save[-1]
        carry = (state, first, saved_at(first, t_save), t_save <= state.t, jnp.zeros(()))

        def go_on(carry):
            return self.active(carry[0], params, t_end) & (carry[0].steps < max_steps)

        def step(carry):
            state, last, values, reached, correction = carry
            state, record = self.advance(state, params, t_end)
            ys = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), last, record)
            values, reached = fill_passed(values, reached, ys, t_save)
            return state, record, values, reached, jnp.maximum(correction, record["correction"])

        final, _, values, reached, correction = jax.lax.while_loop(go_on, step, carry)
        return final, values, reached, correction

    def trajectory(self, params, picked, reached, final, correction, t_save):
        """The `Trajectory` from the records interpolated at the save times (`interpolate`)."""
        status = jnp.where((final.status == Status.OK) & ~reached[-1], Status.MAX_STEPS, final.status)
        fail_time = jnp.where(status == Status.MAX_STEPS, final.t, final.fail_time)
        # Save times never reached (failed or exhausted run) hold NaN.
        picked = {k: jnp.where(jnp.reshape(reached, (-1,) + (1,) * (v.ndim - 1)), v, jnp.nan)
                  for k, v in picked.items()}
        diag = jax.vmap(lambda r, z: _diagnostics(self.seg, r, z, params))(picked["r"], picked["z"])
        return Trajectory(
            jnp.where(reached, t_save, jnp.nan), diag["contact_area"], picked["r"][:, -1], diag["cell_area"],
            diag["volume"], diag["tension"], picked["protrusion"], picked["bound_sites"], final.area_trans,
            picked["r"], picked["z"], status, fail_time, final.fail_check, final.fail_node, final.fail_value,
            final.steps, correction,
        )


def over_batch(fn, params, *rest_axes):
    """`fn(params, *rest)`, vmapped over a batch `Params` (fields holding 1-D arrays) if it is one.

    The batch axis of each field is 0 if it holds a 1-D array, None (shared) if a scalar; the
    other arguments' axes are `rest_axes`.
    """
    axes = jax.tree_util.tree_map(lambda v: 0 if jnp.ndim(v) == 1 else None, params)
    if all(a is None for a in jax.tree_util.tree_leaves(axes, is_leaf=lambda x: x is None)):
        return fn
    return jax.vmap(fn, in_axes=(axes, *rest_axes))


def make_simulator(model, config=Config(), t_end=None, *, devices=None, reverse=True):
    """A pure function `run(params, t_save) -> Trajectory` (jit/vmap/grad-able, not validated).

    The run takes at most `config.budget(t_end)` steps (default t_end: 600 s); a run that needs
    more reports `Status.MAX_STEPS` (rerun with a larger `config.max_steps`). With `reverse`
    (default) it is one `lax.scan` of the whole budget, which reverse mode (`jax.grad`) can
    differentiate; with `reverse=False` a `lax.while_loop` that stops when the run ends
    (`Stepper.sweep`): the same trajectory for the steps the run needs instead of its budget
    (under `vmap`: the steps of its slowest member), for evaluation and forward mode
    (`jax.jvp`, `jax.jacfwd`) only. For a model
    with `passes` = 2 it is preceded by a first pass that finds Eq 11's A_c,trans (`first_pass`):
    a `lax.while_loop` (`Stepper.loop`) on the parameters without their gradients, which ends
    once the latch has closed (under `vmap`: once it has for every member, or the member
    failed or reached the first pass's limits). `t_save` must be
    sorted, with t_save[0] ≥ 0. `params` fields that hold 1-D arrays of one length n are a
    batch (`vmap`; the other fields are shared) and give a `Trajectory` with a leading axis n,
    the members split over the devices of `batch.batch_mesh(devices)` (None: all of
    `jax.devices()`, every process's after `jaxspread.simulation.distributed.initialize`; an int: the first
    that many) and the `Trajectory` replicated on them (`batch.split_over_devices`).
    For concrete runs prefer `simulate`, which validates, runs to the end and can be interrupted.
    """
    from ..physics.models import as_model

    require_float64()
    model = as_model(model)
    max_steps = config.budget(_DEFAULT_T_END if t_end is None else t_end)
    if max_steps > MAX_RUN_STEPS:
        raise ValueError(f"a run to t_end = {t_end:g} s needs about {max_steps} steps; at most {MAX_RUN_STEPS} "
                         "(shorten t_end or raise Config.dt_max)")
    stepper = Stepper(model, config)

    def one(params, t_save):
        t_save = jnp.asarray(t_save, dtype=float)

        if model.passes > 1:
            # The first pass runs to the latch of A_c,trans and hands it to the second as
            # A_trans_ref (`Protrusion.lower_reference`). Gradients hold it at the value handed
            # over (see `Protrusion`), so the first pass runs without them.
            phase, horizon = first_pass(config)
            guess = jax.lax.stop_gradient(params)
            latched = stepper.loop(stepper.start(guess)[0], guess, jnp.asarray(horizon, dtype=float), phase)
            params = params.replace(A_trans_ref=latched.area_trans)
        state, first = stepper.start(params)
        if not reverse:
            final, picked, reached, correction = stepper.sweep(state, first, params, t_save, max_steps)
            return stepper.trajectory(params, picked, reached, final, correction, t_save)
        final, ys = stepper.scan(state, params, t_save[-1], max_steps)
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, ys)
        picked, reached = interpolate(ys, t_save)
        return stepper.trajectory(params, picked, reached, final, jnp.max(ys["correction"]), t_save)

    def run(params, t_save):
        return over_batch(one, params, None)(params, t_save)

    return split_over_devices(run, devices)


def saved_at(record, t_save):
    """Values at every save time all equal to one step's `record` (the start of a sweep)."""
    return interpolate(jax.tree_util.tree_map(lambda a: jnp.stack([a, a]), record), t_save)[0]


def fill_passed(values, reached, ys, t_save):
    """`values` at the save times not `reached` before, filled in where the records `ys` pass
    them (`interpolate`); returns (values, reached)."""
    now_values, now = interpolate(ys, t_save)
    new = now & ~reached
    values = {k: jnp.where(jnp.reshape(new, (-1,) + (1,) * (v.ndim - 1)), now_values[k], v)
              for k, v in values.items()}
    return values, reached | now


def interpolate(ys, t_save):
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
