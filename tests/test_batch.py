"""Batches: `simulate` sharded over forced host devices vs `make_simulator`'s vmap; bad input.

The sharded run needs several devices, which XLA only creates at start-up, so it runs in a
subprocess with `--xla_force_host_platform_device_count=4`; it prints a JSON summary that the
tests here check. Reference: the vmapped `make_simulator` (one `lax.scan`) jitted on one device.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import jaxspread
from jaxspread.simulation import batch, driver

SCRIPT = textwrap.dedent(
    """
    import json
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import jaxspread
    from jaxspread.simulation import driver

    model = jaxspread.get_model("discrete")
    config = jaxspread.Config(n_free=16, n_disk=8, max_steps=32)
    t_save = np.linspace(0.0, 3.0, 4)
    shifts = [0.0, 0.25, 0.5, 0.75]
    params = jaxspread.broadcast_params(jaxspread.Params(rho_l=300.0), site_shift=shifts)
    out = jaxspread.simulate(params, model, t_save, config)
    simulator = jax.jit(jaxspread.make_simulator(model, config, 3.0, devices=1))
    ref = simulator(params, t_save)
    # The noise floor of the arithmetic: two compilations round differently at every operation of
    # every step, which is no larger than every input rounded differently at the level of
    # (steps · machine epsilon), here the run's own response to such a perturbation.
    eps = float(np.finfo(float).eps)
    delta = float(np.max(np.asarray(ref.steps))) * eps
    nudged = simulator(jax.tree_util.tree_map(lambda x: x * (1.0 + delta) if np.issubdtype(np.asarray(x).dtype, np.floating)
                                              else x, params), t_save)
    # A batch of 3 is padded to 4 (one member per device) and stripped again.
    three = jaxspread.simulate(jaxspread.stack_params(
        [jaxspread.Params(rho_l=300.0, site_shift=s) for s in shifts[:3]]), model, t_save, config)
    placed, _, pad = driver._place(params, t_save, 4, None)
    sharding = placed.site_shift.sharding

    def rel(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        assert a.shape == b.shape, (a.shape, b.shape)
        same_nan = bool(np.array_equal(np.isnan(a), np.isnan(b)))
        err = np.abs(a - b) / (1.0 + np.abs(b))
        return float(np.max(np.where(np.isnan(b), 0.0, err))) if same_nan else float("inf")

    leaves, ref_leaves = jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(ref)
    print(json.dumps({
        "devices": len(jax.devices()),
        "leaves": len(leaves) == len(ref_leaves),
        "max_rel": max(rel(a, b) for a, b in zip(leaves, ref_leaves)),
        "floor": max(rel(a, b) for a, b in zip(jax.tree_util.tree_leaves(nudged), ref_leaves)),
        "three_max_rel": max(rel(a, np.asarray(b)[:3]) for a, b in
                             zip(jax.tree_util.tree_leaves(three), ref_leaves)),
        "three_shape": list(three.contact_area.shape),
        "spec_is_batch": sharding.spec == jax.sharding.PartitionSpec("batch"),
        "device_set": len(sharding.device_set),
        "shard_shapes": sorted({tuple(s.data.shape) for s in placed.site_shift.addressable_shards}),
        "n_shards": len(placed.site_shift.addressable_shards),
        "status": np.asarray(out.status).tolist(),
        "steps": np.asarray(out.steps).tolist(),
        "area_end": np.asarray(out.contact_area[:, -1]).tolist(),
    }))
    """
)


@pytest.fixture(scope="module")
def sharded_run():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4",
               JAX_ENABLE_X64="1", JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # the subprocess compiles the sharded and the vmapped simulator (minutes on 2 cores)
def test_sharded_batch_equals_one_device_vmap(sharded_run):
    s = sharded_run
    assert s["devices"] == 4
    assert s["status"] == [0, 0, 0, 0]  # every member reached t = 3 s within the budget
    assert all(0 < k < 32 for k in s["steps"])
    # The runs differ (the rings' shift changes the bonds), so equality is not trivial.
    assert max(s["area_end"]) - min(s["area_end"]) > 1e-3
    assert s["leaves"]
    # Equal to rounding: within 10x the run's response to its inputs perturbed at steps·eps
    # (the arithmetic's floor, measured in the same script), and far below any physical change.
    assert s["floor"] < 1e-9
    assert s["max_rel"] <= 10 * s["floor"]


@pytest.mark.slow  # the subprocess compiles the sharded and the vmapped simulator (minutes on 2 cores)
def test_batch_is_split_over_four_devices(sharded_run):
    s = sharded_run
    assert s["spec_is_batch"]
    assert s["device_set"] == 4 and s["n_shards"] == 4
    assert s["shard_shapes"] == [[1]]


@pytest.mark.slow  # the subprocess compiles the sharded and the vmapped simulator (minutes on 2 cores)
def test_padded_batch_is_stripped_and_unchanged(sharded_run):
    assert sharded_run["three_shape"] == [3, 4]
    assert sharded_run["three_max_rel"] <= 10 * sharded_run["floor"]


def test_batch_builders_agree():
    shifts = np.array([0.0, 0.5])
    a = batch.broadcast_params(jaxspread.Params(mu=200.0), site_shift=shifts)
    b = batch.stack_params([jaxspread.Params(mu=200.0, site_shift=s) for s in shifts])
    for name in jaxspread.physics.params.names():
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert driver.batch_size(a) == 2
    np.testing.assert_array_equal(a.mu, [200.0, 200.0])


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda: batch.broadcast_params(jaxspread.Params(), site_shift=[0.0, 0.5], rho_l=[1.0]),
         ValueError, "one length"),
        (lambda: batch.broadcast_params(jaxspread.Params(), shift=[0.0]), ValueError, "unknown parameter"),
        (lambda: batch.broadcast_params(jaxspread.Params()), ValueError, "at least one field"),
        (lambda: batch.broadcast_params(jaxspread.Params(), s0=[]), ValueError, "empty"),
        (lambda: batch.stack_params([]), ValueError, "at least one"),
        (lambda: batch.stack_params([jaxspread.Params(), 3.0]), TypeError, "not a Params"),
        (lambda: driver.batch_size(jaxspread.Params(s0=np.ones((2, 2)))), ValueError, "1-D and of one length"),
        (lambda: driver.batch_size(jaxspread.Params(s0=np.ones(2), t0=np.ones(3))), ValueError, "of one length"),
        (lambda: batch.batch_mesh(0), ValueError, "choose 1 to"),
        (lambda: batch.batch_mesh(10**6), ValueError, "choose 1 to"),
        (lambda: batch.batch_mesh([]), ValueError, "must not be empty"),
    ],
)
def test_bad_input_raises_clear_errors(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_simulate_validates_before_compiling():
    model = jaxspread.get_model("discrete")
    bad = batch.broadcast_params(jaxspread.Params(), site_shift=[0.0, 1.5])
    with pytest.raises(ValueError, match="site_shift = 1.5"):
        jaxspread.simulate(bad, model, [0.0, 1.0])
    good = batch.broadcast_params(jaxspread.Params(), site_shift=[0.0, 0.5])
    with pytest.raises(ValueError, match="strictly increasing"):
        jaxspread.simulate(good, model, [1.0, 0.5])
    with pytest.raises(TypeError, match="jaxspread.Params"):
        jaxspread.simulate({"s0": [1.0]}, model, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"outside the discrete model's range \(0, 25000\]"):
        jaxspread.simulate(jaxspread.Params(rho_l=1e6), model, [0.0, 1.0])
    with pytest.raises(ValueError, match="outside the discrete model's range"):
        jaxspread.simulate(batch.broadcast_params(jaxspread.Params(), rho_l=[1000.0, 0.0]), model, [0.0, 1.0])
    with pytest.raises(ValueError, match="at most 1000000"):
        jaxspread.simulate(jaxspread.Params(), model, [0.0, 1e9])
    with pytest.raises(ValueError, match="unknown model 'discret'"):
        jaxspread.simulate(jaxspread.Params(), "discret", [0.0, 1.0])
    with pytest.raises(TypeError, match="must be a jaxspread.Model"):
        jaxspread.simulate(jaxspread.Params(), 3, [0.0, 1.0])
    with pytest.raises(ValueError, match="Config.n_free = 2000"):
        jaxspread.Config(n_free=2000)


def test_simulate_refuses_float32():
    code = ("import jaxspread, numpy as np\n"
            "try:\n    jaxspread.simulate(jaxspread.Params(), 'protrusive', np.array([0.0, 1.0]))\n"
            "except RuntimeError as e:\n    print('refused:', e)\n")
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "refused: jaxspread needs float64" in proc.stdout
