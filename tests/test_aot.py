"""Exported programs on disk (dcmjax.aot): a second run reads back what the first wrote and
computes the same numbers; anything in the key that changes makes a new program."""

import os
import subprocess
import sys
import textwrap
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from dcmjax import aot

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Pair(NamedTuple):
    a: jnp.ndarray
    b: jnp.ndarray


def _make(c, name="t"):
    c = jnp.asarray(c)

    def fn(p: Pair, x):
        return {"sum": p.a * x + c, "pair": Pair(p.b - x, jnp.sin(x))}

    return aot.cached_jit(fn, aot.value_digest(c), name)


def _args(n=3):
    return Pair(jnp.arange(n, dtype=float), jnp.ones(n)), jnp.linspace(0.0, 1.0, n)


@pytest.fixture
def export_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("DCMJAX_EXPORT_CACHE", str(tmp_path))
    return tmp_path


def _same(x, y):
    jax.tree_util.tree_map(lambda u, v: np.testing.assert_array_equal(np.asarray(u), np.asarray(v)), x, y)


def test_a_second_instance_reads_back_the_program_and_computes_the_same(export_dir):
    first = _make(2.0)
    out1 = first(*_args())
    assert (first.misses, first.hits) == (1, 0)
    assert len(list(export_dir.glob("t-*.jax"))) == 1
    second = _make(2.0)  # a new process would see only the file
    out2 = second(*_args())
    assert (second.misses, second.hits) == (0, 1)
    assert isinstance(out2["pair"], Pair)
    _same(out1, out2)
    _same(out1, jax.jit(first.fn)(*_args()))


def test_lowered_programs_compile_in_threads_to_the_same_function(export_dir, monkeypatch):
    """``lower(...).compile()`` (what the staged rollouts compile side by side) computes what a
    call does, exported (a miss, then a hit) or plain (no cache), with the output tree."""
    from concurrent.futures import ThreadPoolExecutor

    want = jax.jit(_make(2.0).fn)(*_args())
    with ThreadPoolExecutor(2) as pool:
        fns = list(pool.map(lambda j: j.lower(*_args()).compile(), [_make(2.0), _make(2.0, "u")]))
    reread = _make(2.0)
    fns.append(reread.lower(*_args()).compile())
    assert reread.hits == 1
    monkeypatch.setenv("DCMJAX_EXPORT_CACHE", "")
    fns.append(_make(2.0).lower(*_args()).compile())
    for fn in fns:
        out = fn(*_args())
        assert isinstance(out["pair"], Pair)
        _same(out, want)


def test_a_changed_closed_value_or_shape_makes_a_new_program_not_a_stale_one(export_dir):
    a = _make(2.0)
    a(*_args())
    b = _make(3.0)  # the constant is baked into the program: it is in the key
    out = b(*_args())
    assert b.misses == 1
    np.testing.assert_allclose(np.asarray(out["sum"]), np.arange(3.0) * np.linspace(0, 1, 3) + 3.0)
    c = _make(2.0)
    c(*_args(5))
    assert c.misses == 1
    assert len(list(export_dir.glob("t-*.jax"))) == 3


def test_a_damaged_file_is_exported_afresh(export_dir):
    _make(2.0)(*_args())
    (path,) = export_dir.glob("t-*.jax")
    path.write_bytes(b"not a program")
    again = _make(2.0)
    out = again(*_args())
    assert again.misses == 1
    _same(out, jax.jit(again.fn)(*_args()))


def test_an_empty_setting_keeps_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("DCMJAX_EXPORT_CACHE", "")
    f = _make(2.0)
    f(*_args())
    assert (f.misses, f.hits) == (0, 0)
    assert aot.export_dir() is None


@given(hnp.arrays(np.float64, hnp.array_shapes(max_dims=2, max_side=5), elements=st.floats(-1e3, 1e3)),
       st.integers(0, 24))
def test_value_digest_sees_every_element_the_dtype_and_the_shape(a, k):
    d = aot.value_digest(a)
    assert aot.value_digest(a.copy()) == d
    b = a.copy().reshape(-1)
    b[k % b.size] += 1.0
    assert aot.value_digest(b.reshape(a.shape)) != d
    assert aot.value_digest(a.astype(np.float32)) != d
    assert aot.value_digest(a.reshape(-1, 1)) != d or a.ndim == 2 and a.shape[1] == 1


def test_source_digest_is_stable_in_a_process():
    assert aot.source_digest() == aot.source_digest()
    assert len(aot.source_digest()) == 64


SHARDED = textwrap.dedent("""
    import json, sys, jax, numpy as np
    from dcmjax.sim import LipSweepBackend
    assert len(jax.local_devices()) == 2
    b = LipSweepBackend(settle=0.3, chunk=8, split_batches=False)
    rng = np.random.default_rng(1)
    cols = (np.repeat([0.0, 1.0], 4), rng.uniform(0, 6.28, 8), rng.uniform(5, 40, 8))
    out = b.evaluate(*cols)
    print(json.dumps({"hits": b._run.jitted.hits, "misses": b._run.jitted.misses,
                      "out": {k: np.asarray(v, float).tolist() for k, v in out.items()}}))
""")


def test_a_sharded_lip_sweep_batch_reads_back_its_program_in_a_new_process(tmp_path):
    import json

    def run(cache):
        env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_ENABLE_X64="1",
                   JAX_PLATFORMS="cpu", DCMJAX_EXPORT_CACHE=cache,
                   PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
        res = subprocess.run([sys.executable, "-c", SHARDED], env=env, capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr[-3000:]
        return json.loads(res.stdout.strip().splitlines()[-1])

    cache = str(tmp_path / "exported")
    first, second, plain = run(cache), run(cache), run("")
    assert (first["misses"], first["hits"]) == (1, 0)
    assert (second["misses"], second["hits"]) == (0, 1)
    assert first["out"] == second["out"] == plain["out"]


DIGESTS = textwrap.dedent("""
    from dcmjax.aot import value_digest
    from dcmjax.robots import load_robot
    from dcmjax.sim.mjx_walk_tsc import walk_setup
    robot = load_robot("toro")
    d0, feet, params = walk_setup(robot, 4)
    print(robot.digest(), value_digest(d0, feet, params))
""")


def test_the_walking_backends_key_is_the_same_in_every_process():
    """MJX's trees hold objects whose repr shows a memory address; the key leaves them out."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    outs = [subprocess.run([sys.executable, "-c", DIGESTS], env=env, capture_output=True, text=True, timeout=300)
            for _ in range(2)]
    assert all(o.returncode == 0 for o in outs), outs[0].stderr[-2000:]
    assert outs[0].stdout.split()[-2:] == outs[1].stdout.split()[-2:]


def test_a_cached_result_is_read_back_only_for_the_same_arguments(export_dir):
    calls = []

    def fn(x, y):
        calls.append(1)
        return {"s": x + y, "flag": x > 0}

    x, y = jnp.arange(3.0), jnp.ones(3)
    a = aot.cached_result(fn, (x, y), "k", "r")
    b = aot.cached_result(fn, (x, y), "k", "r")
    assert len(calls) == 1
    _same(a, b)
    assert b["flag"].dtype == jnp.bool_
    c = aot.cached_result(fn, (x, y + 1.0), "k", "r")  # other argument values: computed
    assert len(calls) == 2
    np.testing.assert_array_equal(np.asarray(c["s"]), np.arange(3.0) + 2.0)
    aot.cached_result(fn, (x, y), "other", "r")  # another key
    assert len(calls) == 3


def test_a_host_result_comes_back_as_numpy_and_none_stays_none(export_dir):
    fn = lambda d: (np.cos(np.asarray(d)), None)
    first = aot.cached_result(fn, (np.arange(4.0),), "b", "bounds", host=True)
    again = aot.cached_result(lambda d: 1 / 0, (np.arange(4.0),), "b", "bounds", host=True)  # never called
    assert isinstance(again[0], np.ndarray) and again[1] is None
    np.testing.assert_array_equal(first[0], again[0])


def test_deterministic_start_adds_xla_flag_once(monkeypatch):
    from experiments.startup import start_device

    monkeypatch.setenv("XLA_FLAGS", "--xla_foo=1")
    for _ in range(2):
        start_device(with_mujoco=False, deterministic=True).join()
    assert os.environ["XLA_FLAGS"] == "--xla_foo=1 --xla_gpu_deterministic_ops=true"


def test_unset_options_stay_out_of_the_fingerprint():
    from types import SimpleNamespace

    from experiments.fig5_polar_sweep import drop_unset_options

    extra = {"replan": None, "deterministic": False, "directions": 24}
    drop_unset_options(extra, SimpleNamespace(replan=None, deterministic=False))
    assert extra == {"directions": 24}
    extra = {"replan": 0.5, "deterministic": True}
    drop_unset_options(extra, SimpleNamespace(replan=0.5, deterministic=True))
    assert extra == {"replan": 0.5, "deterministic": True}
    from experiments.fig5_polar_sweep import record_precision

    extra = {"directions": 24}
    assert record_precision(extra, x64=False) == "float32" and extra == {"directions": 24}
    assert record_precision(extra, x64=True) == "float64" and extra == {"directions": 24, "dtype": "float64"}


def test_files_unread_for_a_month_are_pruned_and_reading_keeps_one(export_dir):
    import time

    _make(2.0)(*_args())
    _make(3.0)(*_args())
    month_ago = time.time() - 40 * 86400
    for p in export_dir.glob("t-*.jax"):
        os.utime(p, (month_ago, month_ago))
    (export_dir / "notes.txt").write_text("not ours")
    os.utime(export_dir / "notes.txt", (month_ago, month_ago))
    reader = _make(2.0)
    reader(*_args())  # a read refreshes the file it reads
    assert reader.hits == 1
    _make(4.0)(*_args())  # a write prunes: the 3.0 program, unread for 40 days, goes
    assert len(list(export_dir.glob("t-*.jax"))) == 2 and (export_dir / "notes.txt").exists()
    again = _make(3.0)
    again(*_args())
    assert again.misses == 1  # it was deleted


def test_to_device_casts_every_leaf_and_compiles_nothing():
    """aot.to_device: the tree's leaves on the device with the asked dtype, values unchanged,
    and no program compiled on the way (jnp.asarray of a host value compiles one per shape)."""
    import logging

    from dcmjax.aot import to_device

    tree = {"a": np.arange(5.0), "b": (1.5, np.float64(2.0)), "c": jnp.ones((2, 3), jnp.float32)}
    records = []

    class Grab(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    handler = Grab()
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    old = jax.config.jax_log_compiles
    jax.config.update("jax_log_compiles", True)
    try:
        out = to_device(tree, jnp.float32)
        out_kept = to_device({"x": np.arange(3, dtype=np.int32)})
    finally:
        jax.config.update("jax_log_compiles", old)
        logger.removeHandler(handler)
    assert not [m for m in records if "Compiling" in m or "compilation" in m], records
    for leaf in jax.tree_util.tree_leaves(out):
        assert isinstance(leaf, jax.Array) and leaf.dtype == jnp.float32
    np.testing.assert_array_equal(out["a"], np.arange(5.0))
    assert float(out["b"][0]) == 1.5 and float(out["b"][1]) == 2.0
    assert out_kept["x"].dtype == jnp.int32
