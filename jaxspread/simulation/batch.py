"""Batches of cells: `Params` whose fields hold 1-D arrays of one length, and their device mesh.

Build a batch with `stack_params` (from a list of `Params`) or `broadcast_params` (one `Params`
with some fields replaced by 1-D arrays) and run it with `simulate` or `make_simulator` (one
`vmap`, the members split over the devices of `batch_mesh`: `NamedSharding(mesh,
PartitionSpec("batch"))`, no communication between members). `batch_mesh` spans
`jax.devices()`, which after `jaxspread.simulation.distributed.initialize` are the devices of every process:
the same code then splits a batch over processes and hosts (docs/distributed.md), provided every
process runs the same program with the same batch.
"""

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..physics.params import Params, names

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


def padded_size(n, mesh):
    """The batch size n rounded up to a multiple of the number of devices of `mesh`."""
    return -(-n // mesh.devices.size) * mesh.devices.size


def split_over_devices(fn, devices=None):
    """`fn(params, *rest)` with a batch `params` split over the devices of `batch_mesh(devices)`.

    For traced code (`jit`, `grad`, `jacfwd`): the batch (the fields holding 1-D arrays of one
    length n) is padded to `padded_size` by repeating its last member (valid parameters, so the
    padding cannot fail), constrained to `NamedSharding(mesh, PartitionSpec("batch"))`, and
    every leaf of the result (leading axis: the padded batch) is constrained to be replicated
    and cut back to n. So every process holds the whole result, and what follows (residuals,
    a loss, its gradient) is the same program in every process. The mesh is made when traced,
    i.e. after `jax.distributed.initialize`; a single cell, or one device, runs `fn` unchanged.
    """
    def split(params, *rest):
        sizes = {np.shape(v)[0] for v in jax.tree_util.tree_leaves(params) if np.ndim(v) == 1}
        if len(sizes) != 1:  # a single cell (or a malformed batch, which `fn` reports)
            return fn(params, *rest)
        mesh = batch_mesh(devices)
        if mesh.devices.size == 1:
            return fn(params, *rest)
        n = sizes.pop()
        pad = padded_size(n, mesh) - n
        members = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
        whole = NamedSharding(mesh, PartitionSpec())

        def place(v):
            if np.ndim(v) != 1:
                return v
            v = jnp.asarray(v)
            if pad:
                v = jnp.concatenate([v, jnp.repeat(v[-1:], pad)])
            return jax.lax.with_sharding_constraint(v, members)

        out = fn(jax.tree_util.tree_map(place, params), *rest)
        return jax.tree_util.tree_map(lambda a: jax.lax.with_sharding_constraint(a, whole)[:n], out)

    return split


def to_host(tree):
    """Numpy copies of the arrays of `tree`, gathered from every process where they are split."""
    def host(a):
        if isinstance(a, jax.Array) and not (a.is_fully_addressable or a.is_fully_replicated):
            from jax.experimental import multihost_utils

            return np.asarray(multihost_utils.process_allgather(a, tiled=True))
        return np.asarray(a)

    return jax.tree_util.tree_map(host, tree)
