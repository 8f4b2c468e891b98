"""The inputs the core benchmark (:mod:`experiments.bench_core`) times: one generator tick
and one push-recovery solve in single support with a DCM error that moves the footstep,
and random batches of them (times over the walk, robots with their own footsteps), all as
device arrays of the benchmark dtype."""

from __future__ import annotations

import jax
import jax.numpy as jnp

import dcmjax

# float64 with --x64: experiments.bench_core sets jax_enable_x64 before it imports this module
DTYPE = jnp.float64 if jax.config.jax_enable_x64 else jnp.float32


def on_device(tree):
    """Every leaf (Python floats included) as a device array of the benchmark dtype."""

    def conv(x):
        x = jnp.asarray(x)
        return x.astype(DTYPE) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.block_until_ready(jax.tree.map(conv, tree))


def tick_problem():
    """Params, state and inputs of one tick in single support with a large DCM error."""
    params_py = dcmjax.GeneratorParams(foot=dcmjax.FootShape.rectangle(0.10, 0.06))
    params = on_device(params_py)
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    state = on_device(dcmjax.init_state(footsteps))
    gait = params.gait
    t = float(gait.t_start + 1.0 * gait.t_step + 0.25)  # mid single support of step 2
    ref = dcmjax.dcm_at(dcmjax.plan_dcm(footsteps, gait), gait, jnp.asarray(t, DTYPE))
    xi = ref.xi + jnp.asarray([0.08, 0.05, 0.0], DTYPE)  # well outside the ankle set
    inputs = on_device(dcmjax.GeneratorInputs(jnp.asarray(t, DTYPE), xi, jnp.zeros(2, DTYPE)))
    return params_py, params, state, inputs


def walking_times(key, gait, n_footsteps, batch):
    """Uniform times over the walking phases (single and double supports of steps 1..n-1)."""
    t0 = float(gait.t_start)
    t1 = float(dcmjax.walk_duration(gait, n_footsteps))
    return jax.random.uniform(key, (batch,), DTYPE, minval=t0, maxval=t1 - 1e-4)


def solve_batch(key, plan, gait, batch, sigma=0.05):
    """Random times and measured DCMs: the plan's DCM plus N(0, sigma^2) in x and y."""
    k1, k2 = jax.random.split(key)
    t = walking_times(k1, gait, plan.footsteps.shape[0], batch)
    xi_ref = jax.jit(jax.vmap(dcmjax.dcm_at.raw, in_axes=(None, None, 0)))(plan, gait, t).xi
    noise = sigma * jax.random.normal(k2, (batch, 3), DTYPE)
    xi = xi_ref + noise.at[:, 2].set(0.0)
    return jax.block_until_ready((t, xi))


def robot_batch(key, params, footsteps, batch, sigma=0.05):
    """Robots with their own (perturbed) footsteps, phase code, swing error, time, DCM."""
    k1, k2, k3, k4, k5 = jax.random.split(key, 5)
    n1 = footsteps.shape[0]
    feet = footsteps[None] + jax.random.uniform(k1, (batch, n1, 3), DTYPE, -1.0, 1.0) * jnp.asarray(
        [0.02, 0.01, 0.05], DTYPE
    )
    t = walking_times(k2, params.gait, n1, batch)
    plans = jax.vmap(dcmjax.plan_dcm.raw, in_axes=(0, None))(feet, params.gait)
    xi_ref = jax.vmap(dcmjax.dcm_at.raw, in_axes=(0, None, 0))(plans, params.gait, t).xi
    xi = xi_ref + (sigma * jax.random.normal(k3, (batch, 3), DTYPE)).at[:, 2].set(0.0)
    code = jax.random.randint(k4, (batch,), 0, 2 * n1, jnp.int32)
    swing = 0.01 * jax.random.normal(k5, (batch, 2), DTYPE)
    state = dcmjax.GeneratorState(feet, code, swing)
    inputs = dcmjax.GeneratorInputs(t, xi, 0.5 * swing)
    return jax.block_until_ready((state, inputs))


def solve_problem():
    """Plan of a 10-step walk, the paper's virtual foot, and one instant in single support
    with a DCM error well outside the ankle set (the footstep moves)."""
    gait = on_device(dcmjax.Gait())
    foot = on_device(dcmjax.FootShape.rectangle(0.10, 0.06))
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    plan = on_device(dcmjax.plan_dcm(footsteps, gait))
    t = jnp.asarray(float(gait.t_start + 1.0 * gait.t_step + 0.25), DTYPE)
    xi = on_device(dcmjax.dcm_at(plan, gait, t).xi + jnp.asarray([0.08, 0.05, 0.0], DTYPE))
    return gait, foot, plan, t, xi
