"""Batches of cells: `Params` whose fields hold 1-D arrays of one length, and their device mesh.

Build a batch with `stack_params` (from a list of `Params`) or `broadcast_params` (one `Params`
with some fields replaced by 1-D arrays) and run it with `simulate` (one `vmap`, the members
split over the devices of `batch_mesh`: `NamedSharding(mesh, PartitionSpec("batch"))`, no
communication between members). Multi-host: call `jax.distributed.initialize()` first in every
process, and call `simulate` with the same batch in every process.
"""

import jax
import numpy as np
from jax.sharding import Mesh

from .params import Params, names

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
