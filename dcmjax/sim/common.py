"""Pieces shared by the LIP and MJX rollouts: pushes, swing-foot references, supports."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import polygon, shard
from ..dcm import SINGLE


class Push(NamedTuple):
    """External push on the CoM: constant force over [start, start + duration).

    direction: angle in the xy-plane [rad], 0 = forward (+x), pi/2 = left (+y).
    impulse: |F| * duration [N s] (>= 0). start, duration: [s].
    Fields may also be (k,) arrays: k pushes, whose forces add (the Fig. 4 experiments).
    """

    direction: float = 0.0
    impulse: float = 0.0
    start: float = 0.0
    duration: float = 0.1

    def force(self, t):
        """Force (2,) [N] at time t (the sum over pushes when the fields are (k,))."""
        on = (t >= self.start) & (t < self.start + self.duration)
        mag = jnp.where(on, self.impulse / self.duration, 0.0)
        f = mag * jnp.stack([jnp.cos(self.direction), jnp.sin(self.direction)])
        return f.reshape(2, -1).sum(axis=1)


class SwingDisturbance(NamedTuple):
    """Displacement of the swing foot away from its tracked path (an obstacle, a kick).

    The offset grows linearly from 0 at ``start`` to ``offset`` at ``start + duration``
    and stays until the foot lands; the foot's own tracking does not remove it, so it
    becomes a touchdown error (the paper's Fig. 6 case). Only the swing under way at
    ``start`` is disturbed (the simulator masks later swings). offset: (2,) [m].
    """

    offset: jnp.ndarray = jax.device_put(np.zeros(2))
    start: float = -1.0
    duration: float = 0.1

    def displacement(self, t):
        s = jnp.clip((t - self.start) / self.duration, 0.0, 1.0)
        return s * jnp.asarray(self.offset)


def tie_carry(carry, *inputs):
    """``carry`` (a pytree) with zero added to each leaf, a zero that depends on every
    floating leaf of ``inputs`` (0 x the sum of their finite values; bool leaves are or-ed
    with it). The values are unchanged; what changes is that under ``jax.vmap`` every carry
    leaf varies over the batch (and under ``jax.jvp`` has a tangent) from the first tick
    wherever any input does. Why: jax's scan batching rule re-batches the body until it
    knows which carry entries vary, once per widening; a walking MJX rollout's body (about
    18 000 equations) was batched three times, about 3 s of a cold sweep on this project's
    CPU (the vmapped trace 7.7-9.1 -> 5.0-5.5 s)."""
    leaves = [x for x in jax.tree_util.tree_leaves(inputs)
              if jnp.issubdtype(jnp.result_type(x), jnp.floating)]
    if not leaves:
        return carry
    total = sum(jnp.sum(jnp.where(jnp.isfinite(x), x, 0.0)) for x in leaves)
    zero = 0.0 * total

    def tie(x):
        x = jnp.asarray(x)
        if x.dtype == jnp.bool_:
            return x | (zero != 0.0)
        return x + zero.astype(x.dtype)

    return jax.tree_util.tree_map(tie, carry)


def min_jerk(u):
    """Minimum-jerk blend s(u), s(0)=0, s(1)=1, zero velocity and acceleration at both ends."""
    u = jnp.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2)


def swing_reference(start_xy, target_xy, local_time, t_ss):
    """Reference swing-foot position (2,) on the way from ``start_xy`` to ``target_xy``."""
    return start_xy + min_jerk(local_time / t_ss) * (target_xy - start_xy)


def support_points(foot_vertices, feet_xy_yaw, step, kind, n):
    """Corners of the real support polygon (2N, 2), world frame: its convex hull is the
    support polygon (:func:`dcmjax.hull.project_points` projects onto it without building
    it). The stance foot's corners twice in single support; otherwise both feet's (start:
    feet 0 and 1; walking DS of step i: feet i and i+1; stop: feet n-1 and n)."""
    i = jnp.clip(step, 1, n - 1)
    a_idx = jnp.where(step == 0, 0, jnp.where(step >= n, n - 1, i))
    b_idx = jnp.where(step == 0, 1, jnp.where(step >= n, n, i + 1))
    b_idx = jnp.where(kind == SINGLE, a_idx, b_idx)

    def placed(k):
        f = feet_xy_yaw[k]
        return polygon.rotate(foot_vertices, f[2]) + f[:2]

    return jnp.concatenate([placed(a_idx), placed(b_idx)])


def check_push_setting(feet, push_step: int, push_time: float, t_ss: float, duration: float, settle: float,
                       t_ds: float = 0.0) -> None:
    """ValueError (naming the field) unless the push starts in the single support of a
    right-stance walking step of ``feet`` (n+1, 3), or the double support after it
    (``push_time`` in [0, t_ss + t_ds), relative to the single support's start), and the
    run outlasts it."""
    n = len(feet) - 1
    if not 1 <= push_step <= n - 1:
        raise ValueError(f"push_step: must be a walking step in 1..{n - 1}, got {push_step}")
    if feet[push_step, 1] >= feet[:, 1].mean():
        raise ValueError(f"push_step: step {push_step} is a left stance; the paper pushes in right stance (odd steps)")
    if not 0 <= push_time < t_ss + t_ds:
        raise ValueError(f"push_time: must lie in [0, {t_ss + t_ds:g}) s (the single support and the double "
                         f"support after it), got {push_time}")
    if not duration > 0:
        raise ValueError(f"duration: must be > 0, got {duration}")
    if not settle > duration:
        raise ValueError(f"settle: must exceed the push duration {duration}, got {settle}")


def split_pieces(k: int, piece: int) -> list:
    """``k`` as pieces of ``piece`` plus a remainder < ``piece`` (e.g. 200, 64 -> [64, 64,
    64, 8]): padded to ``piece``, every call of a sweep has one compiled shape. On a CPU
    each new shape costs a trace (about 1 s for the LIP rollout, warm cache) or a compile
    (about 20 s for an MJX one, cold), more than padding one piece per call."""
    return [piece] * (k // piece) + ([k % piece] if k % piece else [])


def level_piece(n_cells: int, n_devices: int = 1, per_device: int = 64, align: int = 8) -> int:
    """Rollouts per call on a CPU so that one bisection level of a sweep (``n_cells`` probes:
    directions x strategies x push times) is one call, or a few equal ones of at most
    ``per_device`` rollouts per device; rounded up to ``align`` x ``n_devices``.

    On a CPU a LIP call costs about a + b x rows per device (measured on 2 cores, 3000 ticks:
    a = 78 ms of per-call kernel overhead, b = 4.6 ms a rollout), so fixed pieces of 64 ran a
    level of 72 cells as 64 + 8 padded to 64 (2 calls, 0.52 s) where one call of 80 takes
    0.26 s. E.g. 72 cells on 2 devices -> 80; 300 -> 3 calls of 112."""
    if n_cells < 1 or n_devices < 1 or per_device < 1 or align < 1:
        raise ValueError(f"level_piece: positive counts needed, got n_cells={n_cells}, n_devices={n_devices}, "
                         f"per_device={per_device}, align={align}")
    cap = per_device * n_devices
    calls = -(-n_cells // cap)
    return shard.round_up(-(-n_cells // calls), align * n_devices)


def evaluate_in_chunks(run_chunk, columns, chunk: int, size, split: int = 0, workers: int = 1) -> dict:
    """Evaluate a batch of cells ``chunk`` at a time for a sweep backend.

    columns: (B,) arrays (e.g. stepping, directions, impulses); each chunk of k cells is
    zero-padded to ``size(k)`` rows (so a few compiled shapes serve every call) and passed
    as ``run_chunk(*padded, k=k)``, which returns a dict of (k,) NumPy arrays. With
    ``split = s > 0`` a chunk is first cut by :func:`split_pieces` (pieces of s), so at
    most one piece per chunk is padded, at the price of more calls: the better choice
    where the work, not the call, costs (a CPU). ``workers`` > 1 runs that many pieces at
    once from threads: on a CPU one small batch keeps about one core busy, and XLA runs
    calls from several threads side by side (calls from one thread run one after another).
    ``run_chunk`` must then be safe to call from threads (a :class:`dcmjax.shard.ShardedBatch`
    compiles each shape once under a lock). Returns the dict of (B,) arrays, in order.
    """
    columns = [np.asarray(col, float) for col in columns]
    m = len(columns[0])
    jobs = []
    for s in range(0, m, chunk):
        c = min(m, s + chunk) - s
        lo = s
        for k in split_pieces(c, split) if split else [c]:
            jobs.append((lo, k))
            lo += k

    def one(job):
        lo, k = job
        n = size(k)
        padded = [np.concatenate([col[lo : lo + k], np.zeros(n - k)]) for col in columns]
        return run_chunk(*padded, k=k)

    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(min(workers, len(jobs))) as pool:
            parts = list(pool.map(one, jobs))
    else:
        parts = [one(j) for j in jobs]
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def evaluate_by_timing(run_chunk, run, run_timed, columns, chunk: int, size, split: int = 0,
                       workers: int = 1) -> dict:
    """A sweep backend's ``evaluate`` over strategy columns (:data:`dcmjax.sweep.STRATEGIES`):
    cells with step timing (``columns[0]`` > 1.5) go to ``run_timed``, the others to ``run``,
    each by :func:`evaluate_in_chunks` as ``run_chunk(run, with_timing, *padded, k=k)``;
    ``with_timing`` asks for the ``ss_change`` column; ``workers`` as there. Without timed cells, exactly the plain
    call (the paper's strategies' numbers never depend on whether timing joins a sweep).
    Returns the dict of (B,) arrays (zeros where a part has no such key)."""
    timed = np.asarray(columns[0]) > 1.5
    if not timed.any():
        return evaluate_in_chunks(lambda *a, k: run_chunk(run, False, *a, k=k), columns, chunk, size, split, workers)
    out = {}
    for mask, fn in ((~timed, run), (timed, run_timed)):
        if mask.any():
            part = evaluate_in_chunks(lambda *a, k, fn=fn: run_chunk(fn, True, *a, k=k), [c[mask] for c in columns],
                                      chunk, size, split, workers)
            for key, v in part.items():
                out.setdefault(key, np.zeros(len(mask), v.dtype))[mask] = v
    return out


def largest_ss_change(ss_change, k: int):
    """(k,) the largest change of a single-support duration in each rollout, signed [s];
    ``ss_change``: (>= k, n+1)."""
    ch = np.asarray(ss_change)[:k]
    return ch[np.arange(k), np.argmax(np.abs(ch), axis=1)]
