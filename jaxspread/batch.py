"""Batches of trajectories: `jax.vmap` over a batch of `Params`, sharded over devices.

A batch is a `Params` whose every leaf is an array with the same leading (batch) axis; build
one with `stack_params` (from a list of `Params`) or `broadcast_params` (one `Params` with some
fields replaced by 1-D arrays). `simulate_batch` runs it with `jax.vmap` on a 1-D device mesh
whose one axis, `"batch"`, splits the batch (`NamedSharding(mesh, PartitionSpec("batch"))`):
each device integrates its share of the trajectories, with no communication (the members are
independent). The batch is padded to a multiple of the device count by repeating its last
member, and the padding is stripped from the result.

Under `vmap` the step's `lax.cond` (skip the step once the last save time is reached) becomes
a select: every member pays for every step of the scan. With `Config.max_steps` None (the
default) the budget is sized from the last save time (`Config.budget`) and the batch is rerun
once with twice the budget if a member runs out; an explicit `max_steps` is used as it is (a
member that runs out reports status 3).

Multi-host: call `jax.distributed.initialize()` first in every process, then pass
`devices=jax.devices()` (all devices of all hosts, the default); every process must call
`simulate_batch` with the same batch (see README, "Multi-device and multi-host batches").
"""

import dataclasses

import equinox as eqx
import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .params import Params, names, validate
from .timeloop import Config, check_save_times, make_simulator

BATCH_AXIS = "batch"


def stack_params(params_list):
    """A batch `Params` (leaves of shape (n,)) from a non-empty sequence of scalar `Params`."""
    params_list = list(params_list)
    if not params_list:
        raise ValueError("stack_params needs at least one Params")
    for i, p in enumerate(params_list):
        if not isinstance(p, Params):
            raise TypeError(f"stack_params: item {i} is a {type(p).__name__}, not a Params")
        shapes = {name: np.shape(getattr(p, name)) for name in names()}
        bad = [name for name, s in shapes.items() if s != ()]
        if bad:
            raise ValueError(f"stack_params: item {i} has non-scalar field(s) {', '.join(bad)}")
    return Params(**{name: np.array([float(getattr(p, name)) for p in params_list]) for name in names()})


def broadcast_params(base=Params(), **fields):
    """A batch `Params`: `base` with the given fields replaced by 1-D arrays of one length n.

    Fields not given are broadcast to (n,). Example: `broadcast_params(Params(mu=1660.0),
    site_shift=np.linspace(0, 1, 16, endpoint=False))`. Unknown names raise `ValueError`.
    """
    if not isinstance(base, Params):
        raise TypeError(f"broadcast_params: base must be a Params, got {type(base).__name__}")
    if not fields:
        raise ValueError("broadcast_params needs at least one field=array to set the batch size")
    unknown = sorted(set(fields) - set(names()))
    if unknown:
        raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; valid names: {', '.join(names())}")
    arrays = {k: np.asarray(v, dtype=float) for k, v in fields.items()}
    lengths = {k: a.shape for k, a in arrays.items()}
    if any(len(s) != 1 for s in lengths.values()) or len({s[0] for s in lengths.values()}) != 1:
        raise ValueError(f"broadcast_params: fields must be 1-D arrays of one length, got shapes {lengths}")
    n = next(iter(lengths.values()))[0]
    if n == 0:
        raise ValueError("broadcast_params: the batch is empty")
    for name in names():
        if name not in arrays:
            value = np.asarray(getattr(base, name), dtype=float)
            if value.shape != ():
                raise ValueError(f"broadcast_params: base field {name} must be a scalar, has shape {value.shape}")
            arrays[name] = np.full(n, float(value))
    return Params(**arrays)


def batch_size(params_batch):
    """The batch size n of a batch `Params` (every leaf of shape (n,)); `ValueError` otherwise."""
    if not isinstance(params_batch, Params):
        raise TypeError(f"expected a batch Params, got {type(params_batch).__name__}")
    shapes = {name: np.shape(getattr(params_batch, name)) for name in names()}
    if any(len(s) != 1 for s in shapes.values()) or len({s[0] for s in shapes.values()}) != 1:
        odd = {k: s for k, s in shapes.items() if len(s) != 1}
        raise ValueError(
            "a batch Params needs every field as a 1-D array of one length (use stack_params or "
            f"broadcast_params); got shapes {odd or shapes}"
        )
    n = next(iter(shapes.values()))[0]
    if n == 0:
        raise ValueError("the batch is empty")
    return n


def batch_mesh(devices=None):
    """A 1-D `Mesh` with axis `"batch"` over `devices` (default: all of `jax.devices()`).

    `devices` may be a sequence of devices or an int (the first that many of `jax.devices()`).
    """
    available = jax.devices()
    if devices is None:
        devices = available
    elif isinstance(devices, (int, np.integer)) and not isinstance(devices, bool):
        if not 1 <= devices <= len(available):
            raise ValueError(f"devices = {devices}: choose 1 to {len(available)} (jax.devices())")
        devices = available[: int(devices)]
    devices = list(devices)
    if not devices:
        raise ValueError("devices must not be empty")
    if len(set(devices)) != len(devices):
        raise ValueError("devices must not repeat")
    return Mesh(np.array(devices), (BATCH_AXIS,))


@eqx.filter_jit
def _run_batch(params, model, t_save, config, sharding, t_end):
    out = jax.vmap(make_simulator(model, config, t_end), in_axes=(0, None))(params, t_save)
    return jax.lax.with_sharding_constraint(out, sharding)


def _global_array(host, sharding):
    """A global array from a host array every process holds in full (multi-host safe)."""
    return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])


def simulate_batch(params_batch, model, t_save, config: Config = Config(), devices=None):
    """Simulate a batch of trajectories, the batch axis sharded over a 1-D device mesh.

    **Arguments:**
    - `params_batch`: a `Params` whose leaves have shape (n,) (`stack_params`,
      `broadcast_params`); validated element by element.
    - `model`: a `models.Model`; `t_save`: sorted save times (s), as for `simulate`.
    - `config`: numerical settings; under `vmap` every member runs every step of the budget.
    - `devices`: None (all of `jax.devices()`), an int (the first that many) or a sequence
      of devices.

    **Returns:** a `Trajectory` whose leaves have the leading batch axis n (contact_area of
    shape (n, len(t_save)), status of shape (n,), ...), sharded over the mesh's devices when
    n is a multiple of their number (otherwise the padded result is sliced back to n).
    """
    n = batch_size(params_batch)
    validate(params_batch)
    t_save = check_save_times(t_save)
    mesh = batch_mesh(devices)
    n_dev = mesh.devices.size
    padded = -(-n // n_dev) * n_dev
    # Padding repeats the last member: valid parameters, so no NaNs or failures appear in it.
    leaves = {
        name: np.concatenate([np.asarray(getattr(params_batch, name), dtype=float),
                              np.repeat(np.asarray(getattr(params_batch, name), dtype=float)[-1:], padded - n)])
        for name in names()
    }
    sharding = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
    params = Params(**{k: _global_array(v, sharding) for k, v in leaves.items()})
    t_dev = _global_array(t_save, NamedSharding(mesh, PartitionSpec()))
    t_end = float(t_save[-1])
    out = _run_batch(params, model, t_dev, config, sharding, t_end)
    if config.max_steps is None and np.any(np.asarray(out.status) == 3):
        retry = dataclasses.replace(config, max_steps=2 * config.budget(t_end))
        out = _run_batch(params, model, t_dev, retry, sharding, t_end)
    if padded != n:
        out = jax.tree_util.tree_map(lambda a: a[:n], out)
    return out
