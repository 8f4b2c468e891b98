"""The core benchmark's baseline: the push-recovery solve ``step_adjustment`` as it was
before issue 13 (commit da782d1), jitted and with the checks of that time. Used by
:mod:`experiments.bench_core_solve`."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import dcmjax
from dcmjax import polygon
from dcmjax.dcm import dcm_from_phase, phase_at
from dcmjax.push import ankle_terms

# The ankle-set polygon and the projection as they were at commit da782d1 (before the
# issue-13 rewrite), composed with the unchanged phase, DCM and ankle-set coefficients:
# a 2 x 2 matmul per rotation, the merge by a one-hot permutation matmul and a cumsum,
# reductions over the size-2 coordinate axis, jnp.ldexp for the edge scale; and the
# checks of that time (the gait and foot checked on every call, through NumPy).


def _old_rotate(vertices, yaw):
    return vertices @ polygon.rotation(yaw).T


def _old_minkowski_sum(a, b):
    ea, eb = polygon.edges(a), polygon.edges(b)

    def angles(e):
        zero = jnp.sum(e * e, axis=-1) == 0
        return jax.lax.stop_gradient(jnp.where(zero, 8.0, polygon.pseudo_angle(e[:, 0], e[:, 1])))

    ang_a, ang_b = angles(ea), angles(eb)
    start = a[jnp.argmin(ang_a)] + b[jnp.argmin(ang_b)]
    e_all, key = jnp.concatenate([ea, eb]), jnp.concatenate([ang_a, ang_b])
    k = key.shape[0]
    pos = jnp.arange(k)
    before = (key[None, :] < key[:, None]) | ((key[None, :] == key[:, None]) & (pos[None, :] < pos[:, None]))
    rank = jnp.sum(before, axis=1)
    steps = (rank[None, :] == pos[:, None]).astype(e_all.dtype) @ e_all
    verts = start + jnp.concatenate([jnp.zeros((1, 2), a.dtype), jnp.cumsum(steps[:-1], axis=0)])
    closed = pos >= jnp.sum(key < 8.0)
    return jnp.where(closed[:, None], start, verts)


def _old_project(vertices, point):
    a = vertices
    e = polygon.edges(a)
    ee = jnp.sum(e * e, axis=-1)
    d = point - a
    de = jnp.sum(d * e, axis=-1)
    finfo = jnp.finfo(ee.dtype)
    ee_max = jax.lax.stop_gradient(jnp.max(ee))
    scale = jnp.where(ee_max >= finfo.tiny, jnp.ldexp(jnp.ones_like(ee_max), jnp.frexp(ee_max)[1]), 1.0)
    ee_n, de_n = ee / scale, de / scale
    nondeg = jax.lax.stop_gradient(ee_n > (64.0 * finfo.eps) ** 2)
    mid = jax.lax.stop_gradient(nondeg & (de_n > 0) & (de_n < ee_n))
    t = jnp.where(mid, de_n / jnp.where(mid, ee_n, 1.0), jnp.where(nondeg & (de_n >= ee_n), 1.0, 0.0))
    q = a + t[:, None] * e
    inside = (jnp.all(jnp.where(nondeg, e[:, 0] * d[:, 1] - e[:, 1] * d[:, 0] >= 0, True)) & jnp.any(nondeg)
              & (polygon.area(a) > 0))
    q_boundary = q[jnp.argmin(jnp.sum((point - q) ** 2, axis=-1))]
    return jnp.where(inside, point, q_boundary), inside


def baseline_step_adjustment(plan, gait, foot, t, xi):
    """``step_adjustment.raw`` with the polygon code of da782d1 (see above)."""
    n = plan.footsteps.shape[0] - 1
    ph = phase_at(gait, n, t)
    ref = dcm_from_phase(plan, gait, ph)
    terms = ankle_terms(plan.footsteps, gait, ph)
    err = jnp.asarray(xi)[:2] - ref.xi[:2]
    poly = _old_minkowski_sum(terms.c_cur * _old_rotate(foot.vertices, terms.yaw_cur),
                              terms.c_next * _old_rotate(foot.vertices, terms.yaw_next))
    err_ankle, _ = _old_project(poly, err)
    err_step = err - err_ankle
    dp = jnp.where(terms.index >= 0, err_step / terms.f_step, 0.0)
    return dcmjax.StepAdjustment(terms.index, dp, terms.f_step, err, err_ankle, err_step)


def _old_finite(name, x):
    if not np.all(np.isfinite(np.asarray(x))):
        raise ValueError(f"{name}: must be finite")


def baseline_checked(jitted):
    """The checked call of da782d1: gait and foot validated on every call."""

    def call(plan, gait, foot, t, xi):
        gait.validate()
        foot.validate()
        if np.shape(t) != ():
            raise ValueError("t: expected a scalar")
        _old_finite("t", t)
        if np.shape(xi) not in ((2,), (3,)):
            raise ValueError("xi: expected shape (2,) or (3,)")
        _old_finite("xi", xi)
        return jitted(plan, gait, foot, t, xi)

    return call
