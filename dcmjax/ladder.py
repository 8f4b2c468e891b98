"""The ladder objective's measure (issue 11): the soft maximum recoverable push per direction
from the survival of a rung ladder of pushes, the area loss, and the per-direction guard of
the tuning aim "no direction worse by more than ``max_drop`` N s" (:func:`floor_penalty`).

:func:`ladder_area` is pure (``jit``/``vmap``/``grad``); the ``check_*`` functions raise a
ValueError naming the field before anything is traced. :mod:`dcmjax.tune_walk` builds the
rollouts whose survival feeds it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def check_ladder(ladder) -> None:
    """ValueError naming ``ladder`` unless it is ascending factors > 0."""
    f = np.asarray(ladder, float)
    if f.ndim != 1 or f.size < 1 or not np.all(np.isfinite(f)) or f[0] <= 0 or np.any(np.diff(f) <= 0):
        raise ValueError(f"ladder: must be ascending factors > 0 of the boundary, got {tuple(ladder)}")


def check_w_worst(w_worst) -> None:
    """ValueError naming ``w_worst`` unless it is a finite weight >= 0."""
    if not (np.isfinite(w_worst) and w_worst >= 0):
        raise ValueError(f"w_worst: must be finite and >= 0, got {w_worst:g}")


def check_max_drop(max_drop, guard_levels: int = 1) -> None:
    """ValueError naming ``max_drop`` unless it is None (no guard) or a finite loss > 0 [N s],
    or naming ``guard_levels`` unless that is an integer >= 1."""
    if max_drop is not None and not (np.isfinite(max_drop) and max_drop > 0):
        raise ValueError(f"max_drop: the largest loss a direction may take must be finite and > 0 N s, got {max_drop:g}")
    if not (np.isfinite(guard_levels) and float(guard_levels) == int(guard_levels) and guard_levels >= 1):
        raise ValueError(f"guard_levels: the floor pushes per direction must be an integer >= 1, got {guard_levels:g}")


def ladder_area(survival, boundary, ladder, w_worst: float = 1.0):
    """The soft maximum recoverable push per direction and the ladder loss.

    survival: (D, K) in [0, 1], rung k of direction d at ``ladder[k] x boundary[d]``, or
    (D, K, T) over T push times; boundary: (D,) [N s]; ladder: (K,) ascending factors.
    Returns (J (D,) [N s], loss) with J_d = b_d sum_k (f_k - f_{k-1}) prod_{i<=k} s_{d,i}
    (f_{-1} = 0; over T push times the mean of each time's J): for 0/1 survival exactly the
    last rung below the first failure, as the sweep reports, and
    loss = -log(mean J^2 / mean b^2) + w_worst mean relu(1 - J / b)."""
    f = jnp.asarray(ladder, survival.dtype)
    df = jnp.diff(jnp.concatenate([jnp.zeros(1, f.dtype), f]))
    s = survival if survival.ndim == 3 else survival[..., None]
    alive = jnp.cumprod(s, axis=1)
    j = boundary * jnp.mean(jnp.sum(df[:, None] * alive, axis=1), axis=-1)
    ratio = jnp.mean(j**2) / jnp.mean(boundary**2)
    tiny = jnp.finfo(survival.dtype).tiny
    shortfall = jnp.mean(jax.nn.relu(1.0 - j / jnp.maximum(boundary, tiny)))
    return j, -jnp.log(jnp.maximum(ratio, tiny)) + w_worst * shortfall


def floor_penalty(survival_floor):
    """The guard of the aim "no direction more than ``max_drop`` N s worse": its penalty.

    survival_floor: (D,), (D, T) or (D, L, T) in [0, 1], the survival (as the ladder's, with
    partial credit for falling late) of each direction's push at its floor b_d - max_drop
    (and at L levels from there down, over T push times). Returns the sum over directions
    and levels of 1 - mean_T s: 0 where every floor push stands, at least
    1 - fall_credit for each one that falls: an exact penalty (at the default fall_credit
    0.5 a fall at the floor costs more than a +60 % area earns, -log 1.6 = 0.47, whichever
    direction it is), not a price the area can pay.

    Why a push at the floor and not a floor on the soft maximum J: J gives a late fall up to
    ``fall_credit`` of its rung, so J can stay above b - max_drop while the sweep's first
    failure lies below it (toro, 285 degrees: J = 22.6 N s over a 22 N s floor, the strict
    sweep 20 N s); the floor push asks the sweep's own question at the floor. The strict
    sweep reads the first failure, and a walking robot can fall at a smaller push and stand
    at a larger one (:mod:`dcmjax.sweep`), so L > 1 levels a sweep resolution apart guard
    the levels just below the floor too."""
    s = survival_floor[:, None] if survival_floor.ndim == 1 else survival_floor
    return jnp.sum(1.0 - jnp.mean(s, axis=-1))


def guarded_rank(entry: dict) -> tuple:
    """A guarded run's order of its log entries, lowest first: (floor pushes that fell,
    loss), i.e. the best step that keeps the guard, else the one that breaks it least."""
    return entry["floor_falls"], entry["loss"]


def floor_kept(entry: dict, earlier: list) -> bool:
    """A backtracking guarded run's acceptance (:func:`dcmjax.optim.optax_loop`'s
    ``accept``): no direction's floor pushes fall more often than at the first step.

    The penalty's gradient only sees how late a floor push falls, not whether it will
    fall, so a step can break the guard where the gradient saw nothing; rejecting it and
    retrying shorter keeps every iterate inside the floors. Compared with the start, not
    with zero: pushes that already fall there (a boundary measured on another gait, a
    run started from tuned parameters) are the start's, and no step need mend them."""
    start = np.asarray(earlier[0]["floor_fallen"], float)
    return bool(np.all(np.asarray(entry["floor_fallen"], float) <= start + 1e-9))
