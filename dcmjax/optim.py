"""The optimizer loop every tuner of the package shares (:mod:`dcmjax.tune` on the LIP,
:mod:`dcmjax.tune_stand` and :mod:`dcmjax.tune_walk` on MJX): Adam after global-norm
clipping, a log line per step, checkpoints of theta and the optax state as JSON leaves."""

from __future__ import annotations

import math
import time

import jax
import jax.numpy as jnp
import numpy as np


def make_optimizer(lr: float = 0.05):
    import optax

    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(lr))


def optax_loop(update, theta, opt_state, steps: int, entry, final_entry, desc: str, postfix=(), progress: bool = True,
               on_step=None, resume=None, rank=None):
    """The loop every tuner shares: ``update(theta, opt_state) -> (theta, opt_state, loss,
    grad_norm, aux)`` per step, ``entry(step, loss, grad_norm, aux, theta, wall_s)`` makes
    the log line for the theta at the start of that step, ``final_entry(theta)`` the last
    one. ``on_step(log, theta, opt_state)``, if given, is called after every step with the
    next theta and optimizer state (a checkpoint: pass them back as ``resume = (log, theta,
    opt_state)`` to go on after a kill, see :func:`checkpoint_leaves`). Returns (the logged
    theta with the lowest loss, log); ``rank(entry)``, if given, orders the log entries
    instead (the lowest wins), e.g. ``(constraint violation, loss)``."""
    log = []
    if resume is not None:
        log, theta, opt_state = list(resume[0]), resume[1], resume[2]
    it = range(len(log), steps)
    bar = None
    if progress:
        from tqdm import tqdm

        it = bar = tqdm(it, desc=desc, unit="step")
    for k in it:
        t0 = time.perf_counter()
        new_theta, opt_state, loss, gnorm, aux = update(theta, opt_state)
        e = entry(k, loss, gnorm, aux, theta, time.perf_counter() - t0)
        if not math.isfinite(e["loss"]):
            raise FloatingPointError(f"non-finite loss at step {k}: {e}")
        log.append(e)
        if bar is not None:
            bar.set_postfix({key: f"{e[key]:.4g}" for key in ("loss",) + tuple(postfix)})
        theta = new_theta
        if on_step is not None:
            on_step(log, theta, opt_state)
    log.append(final_entry(theta))
    rank = (lambda e: e["loss"]) if rank is None else rank
    best = min(range(len(log)), key=lambda i: rank(log[i]))
    dtype = jax.tree_util.tree_leaves(theta)[0].dtype
    return {k: jnp.asarray(v, dtype) for k, v in log[best]["theta"].items()}, log


def checkpoint_leaves(tree) -> list:
    """A pytree (theta, an optax state) as a JSON-ready list of its leaves; rebuild it with
    :func:`restore_leaves` and a tree of the same structure (e.g. ``opt.init(theta)``)."""
    return [np.asarray(x).tolist() for x in jax.tree_util.tree_leaves(tree)]


def restore_leaves(like, leaves):
    """The pytree of ``like``'s structure with ``leaves`` (from :func:`checkpoint_leaves`)."""
    ref, treedef = jax.tree_util.tree_flatten(like)
    if len(ref) != len(leaves):
        raise ValueError(f"checkpoint: {len(leaves)} leaves, the optimizer state has {len(ref)}")
    return jax.tree_util.tree_unflatten(treedef, [jnp.asarray(v, jnp.asarray(r).dtype) for r, v in zip(ref, leaves)])
