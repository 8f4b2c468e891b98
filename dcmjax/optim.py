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
               on_step=None, resume=None, rank=None, accept=None, backtracks: int = 3):
    """The loop every tuner shares: ``update(theta, opt_state) -> (theta, opt_state, loss,
    grad_norm, aux)`` per step, ``entry(step, loss, grad_norm, aux, theta, wall_s)`` makes
    the log line for the theta at the start of that step, ``final_entry(theta)`` the last
    one. ``on_step(log, theta, opt_state)``, if given, is called after every step with the
    next theta and optimizer state (a checkpoint: pass them back as ``resume = (log, theta,
    opt_state)`` to go on after a kill, see :func:`checkpoint_leaves`). Returns (the logged
    theta with the lowest loss, log); ``rank(entry)``, if given, orders the log entries
    instead (the lowest wins), e.g. ``(constraint violation, loss)``.

    ``accept(entry, earlier_entries) -> bool``, if given, makes it a backtracking loop: a
    step whose entry it rejects is taken back, and the step from the last accepted theta
    is retried at half its length (the optimizer state as it was after that step), at
    most ``backtracks`` times in a row before the loop stops; the first entry is always
    accepted (there is nothing to go back to). Entries get ``accepted``, and only accepted
    ones can be returned. E.g. a constraint measured by the objective's own rollouts that
    its gradient cannot see (a push that must not fall)."""
    check_backtracks(backtracks)
    log = []
    if resume is not None:
        log, theta, opt_state = list(resume[0]), resume[1], resume[2]
    last_ok, proposal, tries = _backtrack_state(log, theta, opt_state) if accept is not None else (None, None, 0)
    it = range(len(log), steps)
    bar = None
    if progress:
        from tqdm import tqdm

        it = bar = tqdm(it, desc=desc, unit="step")
    stopped = False
    for k in it:
        t0 = time.perf_counter()
        new_theta, new_state, loss, gnorm, aux = update(theta, opt_state)
        e = entry(k, loss, gnorm, aux, theta, time.perf_counter() - t0)
        if not math.isfinite(e["loss"]):
            raise FloatingPointError(f"non-finite loss at step {k}: {e}")
        if accept is not None:
            e["accepted"] = not log or bool(accept(e, log))
        log.append(e)
        if bar is not None:
            bar.set_postfix({key: f"{e[key]:.4g}" for key in ("loss",) + tuple(postfix)})
        if e.get("accepted", True):
            last_ok, proposal, tries = theta, (new_theta, new_state), 0
            theta, opt_state = new_theta, new_state
        else:
            tries += 1
            if tries > backtracks:
                stopped = True
                break
            theta, opt_state = _halfway(last_ok, proposal[0], tries), proposal[1]
        if on_step is not None:
            on_step(log, theta, opt_state)
    if not stopped:
        e = final_entry(theta)
        if accept is not None:
            e["accepted"] = bool(accept(e, log))
        log.append(e)
    best = best_index(log, rank)
    dtype = jax.tree_util.tree_leaves(theta)[0].dtype
    return {k: jnp.asarray(v, dtype) for k, v in log[best]["theta"].items()}, log


def best_index(log, rank=None) -> int:
    """The index of the entry :func:`optax_loop` returns: the lowest ``rank(entry)``
    (default: the loss) among the accepted entries (every entry without ``accepted``)."""
    rank = (lambda e: e["loss"]) if rank is None else rank
    return min(range(len(log)), key=lambda i: (not log[i].get("accepted", True), rank(log[i])))


def check_backtracks(backtracks) -> None:
    """ValueError naming ``backtracks`` unless it is an integer >= 0."""
    if not (np.isfinite(backtracks) and float(backtracks) == int(backtracks) and backtracks >= 0):
        raise ValueError(f"backtracks: the halvings of a rejected step must be an integer >= 0, got {backtracks:g}")


def _halfway(base, full, tries: int):
    """``base + (full - base) / 2**tries``: the retried step from ``base``."""
    return jax.tree_util.tree_map(lambda b, f: b + (f - b) * 0.5**tries, base, full)


def _backtrack_state(log, theta, opt_state):
    """(last accepted theta, (its full step's theta, optimizer state), rejections since)
    as :func:`optax_loop` had them when it checkpointed ``log, theta, opt_state``: the
    checkpointed theta is the full step from the last accepted entry's theta, or after r
    rejections the step at 1 / 2**r of its length, so the full step is recovered."""
    if not log:
        return None, None, 0
    i = max(j for j, e in enumerate(log) if e.get("accepted", True))
    base = {k: jnp.asarray(log[i]["theta"][k], jnp.asarray(v).dtype) for k, v in theta.items()}
    tries = len(log) - 1 - i
    full = jax.tree_util.tree_map(lambda b, t: b + (t - b) * 2.0**tries, base, theta)
    return base, (full, opt_state), tries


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
