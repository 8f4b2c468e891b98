"""The gradient of a Gaussian-smoothed objective, estimated from antithetic samples.

For an objective that is only piecewise smooth at the scale of its parameters (a walking
robot's loss: every touchdown tick, friction-cone clip and fall moves with them), the exact
derivative (``jax.jvp``) is the derivative of one tiny smooth piece and says nothing about
the jumps between pieces, which is where recovery is won or lost. The smoothed objective

    L_s(theta) = E_eps[L(theta + sigma eps)],   eps ~ N(0, I)

is smooth at the scale ``sigma``, and its gradient has the unbiased antithetic estimate
(Nesterov and Spokoiny 2017, "Random gradient-free minimization of convex functions")

    g = 1 / (2 sigma N) sum_i (L(theta + sigma eps_i) - L(theta - sigma eps_i)) eps_i,

equal in expectation to grad L_s for any integrable L; for a quadratic L each pair's
difference quotient is exactly eps_i . grad L. The 2N + 1 evaluations (the centre gives the loss and its aux) run as one batched
call. The samples are drawn from a seed and the parameters' bytes, so a given theta always
gets the same estimate (a resumed tuning run repeats an uninterrupted one).
"""

from __future__ import annotations

import hashlib

import jax
import jax.numpy as jnp
import numpy as np


def check_settings(sigma, samples) -> None:
    """ValueError naming ``sigma`` (must be > 0) or ``samples`` (an integer >= 1)."""
    if not sigma > 0:
        raise ValueError(f"sigma: must be > 0, got {sigma}")
    if int(samples) != samples or samples < 1:
        raise ValueError(f"samples: must be an integer >= 1, got {samples}")


def smoothed_value_and_grad(value, names, dtype, sigma: float = 0.15, samples: int = 6, seed: int = 0):
    """``theta -> (loss, grad, aux)`` like :func:`dcmjax.tune.mjx_value_and_jacfwd`, with
    ``grad`` the antithetic estimate of the gradient of the Gaussian-smoothed loss.

    value: ``theta (dict of scalars) -> (loss, aux)``, jit/vmap-able; names: the keys of
    theta, in a fixed order; sigma (> 0): the smoothing scale in theta's (unconstrained)
    units; samples (>= 1): antithetic pairs N per estimate. loss and aux are those at theta.
    """
    check_settings(sigma, samples)
    names = tuple(names)
    n = int(samples)

    @jax.jit
    def batch(theta_vec, eps):
        pts = jnp.concatenate([theta_vec[None], theta_vec + sigma * eps, theta_vec - sigma * eps])
        losses, aux = jax.vmap(lambda v: value(dict(zip(names, v))))(pts)
        diff = losses[1 : n + 1] - losses[n + 1 :]
        grad = jnp.einsum("i,ip->p", diff, eps) / (2.0 * sigma * n)
        return losses[0], grad, jax.tree_util.tree_map(lambda a: a[0], aux)

    def vg(theta):
        vec = np.asarray([float(theta[k]) for k in names], np.float64)
        digest = hashlib.sha256(vec.tobytes() + np.int64(seed).tobytes()).digest()
        rng = np.random.default_rng(int.from_bytes(digest[:8], "little"))
        eps = rng.standard_normal((n, len(names)))
        loss, grad, aux = batch(jnp.asarray(vec, dtype), jnp.asarray(eps, dtype))
        return loss, dict(zip(names, grad)), aux

    return vg
