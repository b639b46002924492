"""`simulate`: the one entry point for concrete runs, of one cell or of a batch.

It validates everything before compiling, then runs the time loop (`timeloop.Stepper`) in
jit-compiled chunks of `CHUNK` steps until every member has reached the last save time or
failed. Between chunks it prints progress, honours Ctrl-C (`Interrupted`, with the trajectory
so far) and keeps only the values at the save times, so memory does not grow with the number
of steps and no step budget has to be guessed. A batch (`Params` fields holding 1-D arrays) is
one `vmap`, its members split over a 1-D device mesh (`batch.batch_mesh`).

For differentiation, use the pure `make_simulator` (a fixed-length `lax.scan`) instead.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec

from .batch import BATCH_AXIS, batch_mesh, padded_size, to_host
from ..physics.models import as_model
from ..physics.params import Params, names, validate
from .timeloop import (MAX_RUN_STEPS, Config, Status, Stepper, fill_passed, first_pass, last_pass, over_batch,
                       require_float64, saved_at, step_budget)

CHUNK = 64  # steps per compiled call: Ctrl-C and progress are handled between calls
_CAP_FACTOR = 8  # with Config.max_steps None, a run stops after this many times `step_budget`


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during `simulate`; `trajectory` holds what was computed (unreached save times NaN)."""

    def __init__(self, trajectory):
        super().__init__("simulation interrupted")
        self.trajectory = trajectory


def check_save_times(t_save):
    """`t_save` as a float array, or a `ValueError` saying what is wrong with it."""
    t_save = np.asarray(t_save, dtype=float)
    if t_save.ndim != 1 or t_save.size == 0 or not np.all(np.isfinite(t_save)):
        raise ValueError("t_save must be a non-empty 1-D array of finite times (s)")
    if t_save[0] < 0 or np.any(np.diff(t_save) <= 0):
        raise ValueError("t_save must be non-negative and strictly increasing")
    return t_save


def batch_size(params):
    """None for a single cell, n for a batch (fields that are 1-D arrays of one length n)."""
    if not isinstance(params, Params):
        raise TypeError(f"params must be a jaxspread.Params, got {type(params).__name__}")
    shapes = {name: np.shape(getattr(params, name)) for name in names()}
    batched = {k: s for k, s in shapes.items() if s != ()}
    if not batched:
        return None
    if any(len(s) != 1 for s in batched.values()) or len(set(batched.values())) != 1:
        raise ValueError(f"a batch needs its array fields 1-D and of one length; got shapes {batched}")
    n = next(iter(batched.values()))[0]
    if n == 0:
        raise ValueError("the batch is empty")
    return n


def check(params, model, t_save, config):
    """Everything `simulate` checks before compiling: (model, t_save, batch size) or an error."""
    require_float64()
    model = as_model(model)
    if not isinstance(config, Config):
        raise TypeError(f"config must be a jaxspread.Config, got {type(config).__name__}")
    n = batch_size(params)
    validate(params)
    model.check(params)
    t_save = check_save_times(t_save)
    need = step_budget(config, t_save[-1])
    if need > MAX_RUN_STEPS:
        raise ValueError(f"a run to t = {t_save[-1]:g} s needs about {need:.3g} steps (Δt_max = "
                         f"{config.dt_max:g} s); at most {MAX_RUN_STEPS} are allowed: shorten the run")
    return model, t_save, n


def simulate(params, model, t_save, config: Config = Config(), *, devices=None):
    """Simulate one cell, or a batch of cells, and return the trajectory at the save times.

    **Arguments:**
    - `params`: a `Params` (interface units µm, s, Pa, mN/m). Fields holding 1-D arrays of one
      length n make a batch of n cells (`batch.stack_params`, `batch.broadcast_params`); scalar
      fields are shared.
    - `model`: a `Model` or a model name (`MODELS`).
    - `t_save`: strictly increasing save times ≥ 0 (s); the run ends at the last one.
    - `config`: numerical settings (`Config`); `config.progress` > 0 prints progress.
    - `devices`: a batch's devices: None (all of `jax.devices()`), an int (the first that
      many) or a sequence of devices. Multi-host: call `jax.distributed.initialize()` first and
      call `simulate` with the same batch in every process.

    **Returns:** a `Trajectory` of numpy arrays (a batch adds a leading axis n to every field):
    at each save time `t` (s), `contact_area` (µm²), `contact_radius` (µm), `cell_area` (µm²),
    `volume` (µm³), `tension` (mN/m), `protrusion` (Pa), `bound_sites`, the shape `r`, `z`
    (µm, pole first); per run `status` (`Status`), `fail_time` (s), `steps` and
    `volume_correction`. A run that fails does not raise: its `status` says why, `fail_time`
    when, and the save times it did not reach hold NaN.

    **Raises:** `ValueError` / `TypeError` for bad input (before compiling), `RuntimeError`
    if float64 is not enabled, `Interrupted` on Ctrl-C (with the partial trajectory).
    """
    model, t_save, n = check(params, model, t_save, config)
    cap = config.max_steps if config.max_steps is not None else _CAP_FACTOR * step_budget(config, t_save[-1])
    every = config.progress
    # The budget and the progress interval act here, between chunks: keep them out of the
    # compiled functions' static arguments, so that changing them does not recompile.
    config = dataclasses.replace(config, max_steps=None, progress=0)
    if n is not None and model.passes > 1:
        # The next pass sets A_trans_ref per member: batched from the start, so no recompile.
        params = params.replace(A_trans_ref=np.broadcast_to(np.asarray(params.A_trans_ref, float), (n,)))
    params, t_dev, n_pad = _place(params, t_save, n, devices)
    for k in range(model.passes):
        last = k == model.passes - 1
        if every and model.passes > 1:
            print(f"  pass {k + 1} of {model.passes}: " + ("the trajectory" if last else "finding A_c,trans (Eq 11)"),
                  flush=True)
        phase, t_end = (last_pass(), t_save[-1]) if last else first_pass(config)
        carry = _start(model, config, params, t_dev)
        steps, shown = 0, 0
        try:
            while True:
                carry, active = _chunk(model, config, params, t_dev, carry, phase, jnp.asarray(t_end, dtype=float))
                steps += CHUNK
                active = to_host(active)  # split over processes in a multi-process run
                if every and steps // every > shown:
                    shown = steps // every
                    _print_progress(to_host(carry[0]), active)
                if not active.any() or (last and steps >= cap):  # a first pass ends within its Phase
                    break
        except KeyboardInterrupt:
            raise Interrupted(_finish(model, config, params, t_dev, carry, n, n_pad, interrupted=True)) from None
        if not last:
            # The next pass divides Eq 11's lower branch by the A_c,trans this one latched.
            params = params.replace(A_trans_ref=carry[0].area_trans)
    return _finish(model, config, params, t_dev, carry, n, n_pad)


def _place(params, t_save, n, devices):
    """Params and save times on the devices: a batch padded to a multiple of them and split.

    Every field becomes an array, so that the compiled pieces trace parameter values instead of
    recompiling for each (`eqx.filter_jit` holds Python floats static). The class is kept, so a
    subclass of `Params` with fields of its own (benchmarks/reference_audit.py) keeps them.
    """
    cls, fields = type(params), [f.name for f in dataclasses.fields(params)]
    if n is None:
        return cls(**{name: jnp.asarray(getattr(params, name), float) for name in fields}), jnp.asarray(t_save), 0
    mesh = batch_mesh(devices)
    padded = padded_size(n, mesh)
    shard = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))

    def leaf(v):
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            return _global(a, NamedSharding(mesh, PartitionSpec()))
        # Padding repeats the last member: valid parameters, so no failures appear in it.
        return _global(np.concatenate([a, np.repeat(a[-1:], padded - n)]), shard)

    placed = cls(**{name: leaf(getattr(params, name)) for name in fields})
    return placed, _global(t_save, NamedSharding(mesh, PartitionSpec())), padded - n


def _global(host, sharding):
    """A global array from a host array that every process holds in full (multi-host safe)."""
    return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])


@eqx.filter_jit
def _start(model, config, params, t_save):
    """The carry of the chunked loop: (state, last record, values at the save times, reached, correction)."""
    stepper = Stepper(model, config)

    def one(params):
        state, first = stepper.start(params)
        return state, first, saved_at(first, t_save), jnp.zeros(t_save.shape, bool), jnp.zeros(())

    return over_batch(one, params)(params)


@eqx.filter_jit
def _chunk(model, config, params, t_save, carry, phase, t_end):
    """`CHUNK` steps to `t_end` within the limits of `phase` (a `timeloop.Phase`, traced: both
    passes share one compile); the save times they pass are interpolated and kept."""
    stepper = Stepper(model, config)

    def one(params, state, last, values, reached, correction):
        state, ys = stepper.scan(state, params, t_end, CHUNK, phase)
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), last, ys)
        values, reached = fill_passed(values, reached, ys, t_save)
        last = jax.tree_util.tree_map(lambda a: a[-1], ys)
        carry = (state, last, values, reached, jnp.maximum(correction, jnp.max(ys["correction"])))
        return carry, stepper.active(state, params, t_end, phase)

    return over_batch(one, params, *(0,) * len(carry))(params, *carry)


@eqx.filter_jit
def _trajectory(model, config, params, t_save, carry):
    stepper = Stepper(model, config)

    def one(params, state, last, values, reached, correction):
        return stepper.trajectory(params, values, reached, state, correction, t_save)

    return over_batch(one, params, *(0,) * len(carry))(params, *carry)


def _finish(model, config, params, t_save, carry, n, n_pad, interrupted=False):
    traj = to_host(_trajectory(model, config, params, t_save, carry))
    if n is not None and n_pad:
        traj = jax.tree_util.tree_map(lambda a: a[:n], traj)
    if interrupted:
        stopped = traj.status == Status.MAX_STEPS
        traj = eqx.tree_at(lambda t: t.status, traj, np.where(stopped, int(Status.INTERRUPTED), traj.status))
    return traj


def _print_progress(state, active):
    t, area = np.atleast_1d(np.asarray(state.t)), np.pi * np.atleast_1d(np.asarray(state.r[..., -1])) ** 2
    steps, active = np.atleast_1d(np.asarray(state.steps)), np.atleast_1d(active)
    shown = np.flatnonzero(active) if active.any() else np.arange(t.size)
    text = "  ".join(f"t = {t[k]:8.2f} s  A_c = {area[k]:8.2f} µm²" for k in shown[:4])
    more = f"  (+{shown.size - 4} more)" if shown.size > 4 else ""
    print(f"  step {int(np.max(steps)):6d}: {text}{more}", flush=True)
