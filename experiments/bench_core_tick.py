"""Sections 2, 3 and 5 of the core benchmark (:mod:`experiments.bench_core`): the latency
of one generator tick against the dispatch floor (in this process and in a child with
synchronous dispatch), batched ticks over robots, and where the tick's time goes (its
stages jitted one by one, one call and batched)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import dcmjax
from dcmjax import polygon
from dcmjax.dcm import dcm_from_phase, phase_at
from dcmjax.push import adjustment_from_error, ankle_polygon, ankle_terms, limit_footstep
from experiments.bench_core_problems import DTYPE, on_device, robot_batch, solve_batch, tick_problem
from experiments.bench_core_timing import count_thunks, first_call, latency, med_p90_us, run_sync_child, wall


def measure_tick(quick: bool) -> dict:
    """Section 2 (everything that depends on the dispatch mode)."""
    n_calls, rounds = (600, 3) if quick else (6000, 6)
    params_py, params, state, inputs = tick_problem()
    tick_jit = dcmjax.generator_tick.jitted
    tick_checked = dcmjax.generator_tick

    res = {"compile_s": {}}
    res["compile_s"]["generator_tick.jitted"] = first_call(tick_jit, params, state, inputs)
    res["compile_s"]["generator_tick (checked)"] = first_call(tick_checked, params, state, inputs)
    res["compile_s"]["generator_tick.jitted, Python-float params"] = first_call(tick_jit, params_py, state, inputs)

    _, out = tick_jit(params, state, inputs)
    res["stepping_active"] = bool(out.index >= 0) and bool(jnp.any(out.dp != 0))
    vec = lambda x: "(" + ", ".join(f"{float(v):+.4f}" for v in np.asarray(x)) + ")"  # noqa: E731
    res["tick_check"] = {
        "kind": int(out.kind), "step": int(out.step), "index": int(out.index),
        "xi_error": vec(out.xi_error), "dp": vec(out.dp), "dp_unlimited": vec(out.dp_unlimited),
    }

    x_small = jnp.zeros(3, DTYPE)
    floor = jax.jit(lambda x: x + 1)
    res["compile_s"]["floor jit(x + 1)"] = first_call(floor, x_small)
    leaves = jax.tree.leaves((params, state, inputs))
    n_out = len(jax.tree.leaves(jax.eval_shape(tick_jit, params, state, inputs)))
    sig_floor = jax.jit(lambda *xs: tuple(xs[k % len(xs)] + 1 for k in range(n_out)))
    res["compile_s"]["floor, tick signature"] = first_call(sig_floor, *leaves)
    res["n_in"], res["n_out"] = len(leaves), n_out

    # diagnostic: the same tick with one input and one output array (ravel_pytree)
    from jax.flatten_util import ravel_pytree

    flat_in, unravel = ravel_pytree((params, state, inputs))
    tick_packed = jax.jit(lambda v: ravel_pytree(dcmjax.generator_tick.raw(*unravel(v)))[0])
    res["compile_s"]["tick, packed in/out (diagnostic)"] = first_call(tick_packed, flat_in)

    cases = {
        "floor": (floor, (x_small,)),
        "tick_packed": (tick_packed, (flat_in,)),
        "tick": (tick_jit, (params, state, inputs)),
        "floor_sig": (sig_floor, tuple(leaves)),
        "tick_checked": (tick_checked, (params, state, inputs)),
        "tick_pyfloat": (tick_jit, (params_py, state, inputs)),
    }
    lat = latency(cases, n_calls, rounds)
    res["latency_us"] = {k: med_p90_us(v) for k, v in lat.items()}
    res["n_calls"] = len(lat["tick"])
    res["thunks"], res["ynn"], res["max_buffer"] = count_thunks(tick_jit, params, state, inputs)
    return res


def measure_tick_sync_child(quick: bool, x64: bool):
    """Section 2 again in a child process with jax_cpu_enable_async_dispatch=False."""
    return run_sync_child("--tick-only", quick, x64)


def measure_throughput(quick: bool) -> dict:
    """Section 3: ticks/s (the solves are in section 1)."""
    res = {"tick": []}
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    key = jax.random.PRNGKey(0)
    min_time, min_reps = (0.2, 3) if quick else (1.5, 5)

    params = on_device(dcmjax.GeneratorParams(foot=dcmjax.FootShape.rectangle(0.10, 0.06)))
    tick_v = jax.vmap(dcmjax.generator_tick.raw, in_axes=(None, 0, 0))
    for b in [1_000, 10_000] if quick else [1_000, 100_000]:
        state, inputs = robot_batch(jax.random.fold_in(key, 7 * b), params, footsteps, b)
        fn = jax.jit(tick_v)
        tc = first_call(fn, params, state, inputs)
        for _ in range(3):
            jax.block_until_ready(fn(params, state, inputs))
        dt, reps = wall(fn, (params, state, inputs), min_time, min_reps)
        _, out = fn(params, state, inputs)
        moved = float(jnp.mean(jnp.any(out.dp != 0, axis=-1)))
        res["tick"].append(dict(batch=b, compile_s=tc, time_s=dt, reps=reps, per_s=b / dt, moved=moved))
    return res


def profile_stages(quick: bool) -> dict:
    """Section 5: the tick's stages jitted one by one (latency) and batched (throughput)."""
    _, params, state, inputs = tick_problem()
    gait, foot, feet = params.gait, params.foot, state.footsteps
    n = feet.shape[0] - 1
    plan = dcmjax.plan_dcm(feet, gait)
    ph = phase_at(gait, n, inputs.t)
    ref = dcm_from_phase(plan, gait, ph)
    terms = ankle_terms(plan.footsteps, gait, ph)
    err = inputs.xi[:2] - ref.xi[:2]
    poly = ankle_polygon(terms, foot)
    stance = feet[2]
    stages = {
        "phase_at": (lambda g, t: phase_at(g, n, t), (gait, inputs.t)),
        "plan_dcm (backward recursion)": (dcmjax.plan_dcm.raw, (feet, gait)),
        "dcm_from_phase": (dcm_from_phase, (plan, gait, ph)),
        "ankle_terms": (ankle_terms, (plan.footsteps, gait, ph)),
        "polygon.rotate": (polygon.rotate, (foot.vertices, terms.yaw_cur)),
        "ankle_polygon (rotate x2 + Minkowski sum)": (ankle_polygon, (terms, foot)),
        "polygon.project": (polygon.project, (poly, err)),
        "adjustment_from_error (polygon + project)": (adjustment_from_error, (terms, foot, err)),
        "limit_footstep": (limit_footstep, (feet[3, :2], stance, params.limits)),
        "step_adjustment (phase..adjustment)": (dcmjax.step_adjustment.raw, (plan, gait, foot, inputs.t, inputs.xi)),
        "generator_tick (all)": (dcmjax.generator_tick.raw, (params, state, inputs)),
    }
    jitted = {k: (jax.jit(f), a) for k, (f, a) in stages.items()}
    for f, a in jitted.values():
        jax.block_until_ready(f(*a))
    n_calls, rounds = (300, 2) if quick else (3000, 3)
    lat = latency(jitted, n_calls, rounds, warm=100)
    res = {"latency": {}, "thunks": {}, "batched": {}}
    for k, (f, a) in jitted.items():
        res["latency"][k] = med_p90_us(lat[k])
        res["thunks"][k] = count_thunks(f, *a)

    # batched stages of the push-recovery solve
    b = 10_000 if quick else 100_000
    t, xi = solve_batch(jax.random.PRNGKey(1), plan, gait, b)
    V = jax.vmap
    phs = jax.jit(V(lambda t: phase_at(gait, n, t)))(t)
    refs = jax.jit(V(lambda p: dcm_from_phase(plan, gait, p)))(phs)
    trs = jax.jit(V(lambda p: ankle_terms(plan.footsteps, gait, p)))(phs)
    errs = xi[:, :2] - refs.xi[:, :2]
    polys = jax.jit(V(lambda tr: ankle_polygon(tr, foot)))(trs)
    bstages = {
        "phase_at": (V(lambda t: phase_at(gait, n, t)), (t,)),
        "dcm_from_phase": (V(lambda p: dcm_from_phase(plan, gait, p)), (phs,)),
        "ankle_terms": (V(lambda p: ankle_terms(plan.footsteps, gait, p)), (phs,)),
        "ankle_polygon (rotate x2 + Minkowski sum)": (V(lambda tr: ankle_polygon(tr, foot)), (trs,)),
        "polygon.project": (V(polygon.project), (polys, errs)),
        "step_adjustment (all)": (V(lambda t, x: dcmjax.step_adjustment.raw(plan, gait, foot, t, x)), (t, xi)),
    }
    min_time, min_reps = (0.2, 3) if quick else (1.0, 5)
    for k, (f, a) in bstages.items():
        f = jax.jit(f)
        jax.block_until_ready(f(*a))
        dt, _ = wall(f, a, min_time, min_reps)
        res["batched"][k] = (b, dt, b / dt)
    return res
