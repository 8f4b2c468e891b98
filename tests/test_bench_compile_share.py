"""experiments.bench_compile_share: its program statistics on a small jitted function whose
operations are known, and its bad option named before anything is traced."""

import jax
import jax.numpy as jnp
import pytest

from experiments.bench_compile_share import main, program_stats


def test_program_stats_counts_a_known_program():
    small = program_stats(jax.jit(lambda x: x + 1.0), jnp.zeros(4))
    bigger = program_stats(jax.jit(lambda x: jnp.sin(x) * jnp.cos(x) + jnp.sum(x ** 2)), jnp.zeros(4))
    assert 1 <= small["stablehlo_ops"] < bigger["stablehlo_ops"]
    assert small["trace_s"] >= 0 and small["compile_s"] > 0 and bigger["fusions"] >= 1


def test_bad_batch_is_named():
    with pytest.raises(ValueError, match="^batch: must be >= 1"):
        main(["--batch", "0"])
