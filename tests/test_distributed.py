"""A batch split over two processes (`jaxspread.simulation.distributed`) against one process.

Two local CPU processes (one device each) join one JAX runtime and compute the loss ½‖r‖² and
its gradient Jᵀr (J by forward-mode AD through the simulator) of a fit problem whose four
simulations, one per ligand density, are one batch: two run in each process. A third process,
alone, with two host devices (`--xla_force_host_platform_device_count=2`), computes the same.
Reference: that one-process run, to 1e-10 relative. It has two devices so that each device runs
the same batch of 2 in both: the test isolates what several processes change. (Against one
device holding all 4, the compiled program differs, its rounding at 1e-16 grows through the
forward-mode tangents, and the gradient differed by 4e-10 relative, the loss by 2e-13.) The worker
(`tests/distributed_worker.py`) also records the batch each device saw, so a run that did not
split its batch cannot pass. The three processes run at once; each compiles the simulator's
forward-mode Jacobian at XLA optimization level 0 (the same in all three), which is most of the
time.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

WORKER = Path(__file__).with_name("distributed_worker.py")
NO_COLLECTIVES = 3  # the worker's exit status when cross-process collectives cannot run
TIMEOUT = 420  # s for all three processes together


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_workers(tmp_path):
    """{"one": result, 0: result, 1: result}: the one-process run and the two processes'."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("XLA_", "JAX_"))}
    env.update(JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_backend_optimization_level=0", OPENBLAS_NUM_THREADS="1",
               PYTHONUNBUFFERED="1")
    coordinator = f"127.0.0.1:{free_port()}"
    commands = {"one": [str(tmp_path / "one")]}
    one_env = dict(env, XLA_FLAGS=env["XLA_FLAGS"] + " --xla_force_host_platform_device_count=2")
    for i in (0, 1):
        commands[i] = [str(tmp_path / "two"), "--coordinator", coordinator, "--num-processes", "2",
                       "--process-id", str(i)]
    procs, logs = {}, {}
    try:
        for key, argv in commands.items():
            logs[key] = open(tmp_path / f"log.{key}", "w+")
            procs[key] = subprocess.Popen([sys.executable, str(WORKER), "--out", *argv],
                                          env=one_env if key == "one" else env, stdout=logs[key],
                                          stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + TIMEOUT
        for key, proc in procs.items():
            try:
                proc.wait(timeout=max(deadline - time.monotonic(), 1.0))
            except subprocess.TimeoutExpired:
                pytest.fail(f"the workers did not finish within {TIMEOUT} s; {key!r} said:\n{tail(logs[key])}")
    finally:
        for proc in procs.values():  # a process that hangs in a collective would wait forever
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    codes = {key: proc.returncode for key, proc in procs.items()}
    if codes[0] == NO_COLLECTIVES or codes[1] == NO_COLLECTIVES:
        pytest.skip(f"this platform cannot run cross-process CPU collectives:\n{tail(logs[0])}")
    for key, code in codes.items():
        assert code == 0, f"worker {key!r} exited with {code}:\n{tail(logs[key])}"
    return {"one": json.loads((tmp_path / "one.0").read_text()),
            0: json.loads((tmp_path / "two.0").read_text()), 1: json.loads((tmp_path / "two.1").read_text())}


def tail(log, n=3000):
    log.flush()
    log.seek(0)
    return log.read()[-n:]


pytestmark = pytest.mark.slow  # three processes compile the simulator's Jacobian: 1 to 3 min on 2 cores


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run_workers(tmp_path_factory.mktemp("distributed"))


def test_two_processes_give_the_one_process_loss_and_gradient(results):
    one = results["one"]
    assert np.isfinite(one["loss"]) and one["loss"] > 0
    g_one = np.asarray(one["gradient"])
    assert np.count_nonzero(g_one) == g_one.size  # every unknown moves the loss: no trivial zeros
    for i in (0, 1):
        two = results[i]
        assert two["status"] == one["status"] == [0, 0, 0, 0]
        assert two["steps"] == one["steps"]
        assert abs(two["loss"] - one["loss"]) <= 1e-10 * abs(one["loss"])
        np.testing.assert_allclose(two["gradient"], g_one, rtol=1e-10, atol=0.0)
    # Replicated results: both processes hold the same numbers, bit for bit.
    assert results[0]["loss"] == results[1]["loss"] and results[0]["gradient"] == results[1]["gradient"]


def test_the_batch_is_split_over_the_processes(results):
    one, two = results["one"], (results[0], results[1])
    assert (one["process_count"], one["devices"], one["local_devices"]) == (1, 2, 2)
    assert [t["process_index"] for t in two] == [0, 1]
    assert all((t["process_count"], t["devices"], t["local_devices"]) == (2, 2, 1) for t in two)
    # A batch of 3 is padded to 4 and split: each process's device sees 2 members, then the
    # padding is cut from the replicated result.
    assert one["shards"] == [2, 2] and all(t["shards"] == [2] for t in two)
    assert all(t["doubled"] == one["doubled"] == [600.0, 2000.0, 6000.0] for t in two)
