"""Several processes, on one host or many, as one JAX runtime (`jax.distributed`).

Call `initialize` at the start of every process, before any other JAX call; afterwards
`jax.devices()` lists the devices of all processes, and a batch given to `make_simulator`
or `simulate` (`jaxspread.simulation.batch`) is split over all of them: the code that splits a batch over
the GPUs of one host is the same code that splits it over hosts. Every process must run the
same program with the same inputs (the same data, starts and options, in the same order);
results are replicated, so every process holds them, and `is_main()` says which one should write
files. How to launch: docs/distributed.md. Self-check: `python -m jaxspread.simulation.distributed`.
"""

import os
import sys

import jax
import numpy as np

__all__ = ["initialize", "is_main"]


def initialize(coordinator_address=None, num_processes=None, process_id=None, local_device_ids=None, **options):
    """Join this process to a multi-process JAX runtime (`jax.distributed.initialize`).

    **Arguments** (each None: from the environment): `coordinator_address` ("host:port" of
    process 0; else JAX_COORDINATOR_ADDRESS), `num_processes` (else JAX_NUM_PROCESSES),
    `process_id` (0 … num_processes − 1; else JAX_PROCESS_ID), `local_device_ids` (the GPUs
    this process uses; else JAX_LOCAL_DEVICE_IDS, "0,1,2,3"). What is still unset comes from
    JAX's cluster detection (SLURM under `srun`, Open MPI's `mpirun`, Kubernetes, Cloud TPU);
    under SLURM that gives each process the one GPU of its SLURM_LOCALID, i.e. one process per
    GPU. `options` go to `jax.distributed.initialize` (`initialization_timeout`, …).

    CPU processes exchange data through gloo (`jax_cpu_collectives_implementation`), set here
    if unset: without it a computation that spans the CPUs of two processes cannot run.
    A second call does nothing.
    """
    if jax.distributed.is_initialized():
        return
    env = os.environ
    if num_processes is None and env.get("JAX_NUM_PROCESSES"):
        num_processes = int(env["JAX_NUM_PROCESSES"])
    if process_id is None and env.get("JAX_PROCESS_ID"):
        process_id = int(env["JAX_PROCESS_ID"])
    if jax.config.jax_cpu_collectives_implementation in (None, "", "none"):
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address, num_processes, process_id, local_device_ids, **options)


def is_main():
    """Whether this is process 0, the one that prints summaries and writes output files."""
    return jax.process_index() == 0


def self_check():
    """Print this process's place in the runtime and check that a batch splits over all devices.

    A batch of one member per device (plus one, so that it is padded) goes through
    `batch.split_over_devices`; each member is doubled on its device and the replicated result
    is compared in every process. Returns 0 if it holds, 1 if not.
    """
    from .batch import split_over_devices
    from ..physics.params import Params

    initialize()
    n = len(jax.devices()) + 1
    rho = np.arange(1.0, n + 1.0)
    doubled = np.asarray(jax.jit(split_over_devices(lambda p: p.rho_l * 2.0))(Params(rho_l=rho)))
    ok = bool(np.array_equal(doubled, 2.0 * rho))
    print(f"process {jax.process_index()} of {jax.process_count()}: {len(jax.local_devices())} local of "
          f"{len(jax.devices())} devices ({jax.devices()[0].platform}); batch of {n} split and gathered: "
          f"{'ok' if ok else 'WRONG'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(self_check())
