"""Worker of tests/test_distributed.py: loss and gradient of a tiny fit problem, as JSON.

Run alone it is the one-process reference (the test gives it two host devices); with `--coordinator host:port --num-processes N
--process-id i` it is process i of N (`jaxspread.simulation.distributed.initialize`), and the batch of
simulations (one per ligand density) is split over every process's devices. Each process
writes its own result to `--out` with its process index appended, so the test can check that
every process holds the same (replicated) loss and gradient. Exit status 3: a plain JAX sum
over the processes' devices failed, i.e. this platform cannot run cross-process collectives.
"""

import argparse
import json
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxspread import Config, Params, get_model
from jaxspread.simulation import distributed  # noqa: E402
from jaxspread.simulation.batch import split_over_devices  # noqa: E402

DENSITIES = (300.0, 1000.0, 3000.0, 10000.0)  # four runs: two per process on two processes
# Coarse and short: the test is about the distribution, and it has to compile on 2 loaded cores.
CONFIG = Config(n_free=6, n_disk=4, max_steps=64)
T_END = 16.0
NO_COLLECTIVES = 3  # exit status: cross-process collectives do not run here


def problem():
    """Four curves (one per density) of made-up areas: the loss need not be small, only defined.

    The protrusive model with a fixed A_c,trans runs one pass, and forward mode compiles in
    about half the time of reverse mode: the gradient of ½‖r‖² is Jᵀr with the exact J.
    """
    from jaxspread.inference import Curve, CurveSet, ErrorModel, FitProblem, ForwardMode

    t = np.arange(0.0, 13.0, 2.0)
    curves = tuple(Curve(f"cell_{k}", rho, t + 2.0, 8.0 * (1.0 + k) * (1.0 - np.exp(-t / 6.0)) + 1.0)
                   for k, rho in enumerate(DENSITIES))
    return FitProblem(CurveSet(curves), get_model("protrusive", lower_reference="fixed"),
                      ("s0", "mu", "sigma_prot_max"), start=Params(s0=0.7, mu=1660.0, sigma_prot_max=3200.0),
                      config=CONFIG, errors=ErrorModel(absolute=0.5, relative=0.03), dt=2.0, t_end=T_END,
                      jacobian=ForwardMode())


def collectives_work():
    """Whether a computation spanning every process's devices runs (plain JAX, no jaxspread)."""
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()), ("i",))
    n = len(jax.devices())
    x = jax.make_array_from_callback((n,), NamedSharding(mesh, PartitionSpec("i")),
                                     lambda index: np.arange(n, dtype=float)[index])
    total = jax.jit(jnp.sum, out_shardings=NamedSharding(mesh, PartitionSpec()))(x)
    return float(total) == n * (n - 1) / 2


def local_shards():
    """The batch sizes each device sees under `split_over_devices` (recorded by a callback)."""
    seen = []

    def probe(params):
        jax.debug.callback(lambda v: seen.append(int(np.shape(v)[0])), params.rho_l, partitioned=True)
        return params.rho_l * 2.0

    batch = Params(rho_l=np.asarray(DENSITIES[:3]))  # 3 members: padded to 4 on two devices
    out = jax.jit(split_over_devices(probe))(batch)
    jax.block_until_ready(out)
    return seen, np.asarray(out).tolist()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--coordinator")
    ap.add_argument("--num-processes", type=int)
    ap.add_argument("--process-id", type=int)
    a = ap.parse_args()
    if a.coordinator:
        distributed.initialize(a.coordinator, a.num_processes, a.process_id)
    try:
        ok = collectives_work()
    except Exception as e:  # the platform cannot run cross-process collectives: the test skips
        print(f"cross-process collectives failed: {type(e).__name__}: {e}", file=sys.stderr)
        sys.exit(NO_COLLECTIVES)
    if not ok:
        sys.exit("a sum over the processes' devices came out wrong")
    from jaxspread.inference.fitter import prepare

    t0 = time.perf_counter()
    prob = problem()
    objective = prepare(prob, max_steps=CONFIG.max_steps)
    x = prob.pack(prob.start, [2.0] * len(DENSITIES))
    r, jac = (np.asarray(a) for a in objective.jacobian_at(x, 0.0))
    loss, grad = 0.5 * float(r @ r), jac.T @ r
    shards, doubled = local_shards()
    result = {
        "process_index": jax.process_index(), "process_count": jax.process_count(),
        "devices": len(jax.devices()), "local_devices": len(jax.local_devices()),
        "loss": float(loss), "gradient": np.asarray(grad).tolist(),
        "status": np.asarray(objective.status).tolist(), "steps": np.asarray(objective.steps).tolist(),
        "shards": shards, "doubled": doubled, "seconds": time.perf_counter() - t0,
    }
    with open(f"{a.out}.{jax.process_index()}", "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main()
