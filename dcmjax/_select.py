"""A branch-free choice that XLA:CPU runs in nanoseconds.

``jnp.select`` stacks its conditions and takes an ``argmax`` over them: a variadic
reduction that XLA:CPU emits, even fused into a scalar kernel, at about a microsecond on this
project's CPU (issue 13: measured against a nested ``where``, which costs nothing above the
dispatch floor). The nested ``where`` here picks the same values bit for bit.
"""

from __future__ import annotations

import jax.numpy as jnp


def select_first(conditions, choices, default):
    """``jnp.select(conditions, choices, default)``: the choice of the first true condition,
    else ``default`` (broadcast together; dtypes promoted as ``jnp.where`` does), as a
    chain of ``where``."""
    if len(conditions) != len(choices) or not conditions:
        raise ValueError(f"select_first: {len(conditions)} conditions for {len(choices)} choices")
    out = default
    for cond, choice in zip(reversed(conditions), reversed(choices)):
        out = jnp.where(cond, choice, out)
    return out
