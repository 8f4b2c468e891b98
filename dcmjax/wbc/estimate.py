"""DCM estimation task: the measured DCM from the whole-body CoM and the root velocity,
optionally seen late (an estimator's lag) and then predicted forward over the CoPs applied
since (eq. (1) integrated exactly under piecewise-constant VRPs)."""

from __future__ import annotations

import jax.numpy as jnp

from . import kinematics as kin

XI_BUFFER = 32  # ring buffer of measured DCMs for a lag (62 ms at 2 ms steps)


def predict_dcm(xi_late, cops, n, dt, b):
    """The DCM ``n`` physics steps after ``xi_late`` (3,): eq. (1) integrated exactly over
    steps of ``dt`` [s] under the piecewise-constant VRPs ``cops[:n]`` ((m, 2), xy; m >= n,
    the rest ignored). Each step is xi <- g xi + (1 - g) v with g = exp(dt / b), so after n
    steps xi_n = g^n xi_0 + sum_i (1 - g) g^(n-1-i) v_i: one weighted sum, no loop. xy only;
    z is kept. n may be traced."""
    xi_late, cops = jnp.asarray(xi_late), jnp.asarray(cops)
    g = jnp.exp(dt / b)
    i = jnp.arange(cops.shape[0])
    weight = jnp.where(i < n, (1.0 - g) * g ** (n - 1 - i), 0.0)
    return xi_late.at[:2].set(g**n * xi_late[:2] + weight @ cops)


def estimate_dcm(robot, d, k, xi_buf, cop_buf, vel_mix, lag_steps, predict, dt, b):
    """The measured DCM now and the one a controller sees.

    xi = x + b v with x the whole-body CoM and v = ``vel_mix`` * root (free-joint) velocity
    + (1 - ``vel_mix``) * CoM velocity [m]. ``xi_buf`` (XI_BUFFER, 3) holds the DCMs of
    earlier ticks, ``cop_buf`` (XI_BUFFER, 2) the CoPs applied then; tick ``k`` sees the DCM
    of ``lag_steps`` ticks ago, predicted to now by :func:`predict_dcm` where ``predict`` >
    0.5. Returns ``(com, com_vel, v_est, xi_now, xi_seen, xi_buf)``."""
    com, com_vel = kin.com_state(robot, d)
    v_root = d.qvel[robot.root_vadr:robot.root_vadr + 3]
    v_est = vel_mix * v_root + (1.0 - vel_mix) * com_vel
    xi_now = com + b * v_est
    xi_buf = xi_buf.at[k % XI_BUFFER].set(xi_now)
    lag = jnp.minimum(lag_steps, k)  # before t = lag: the oldest there is
    xi_late = xi_buf[(k - lag) % XI_BUFFER]
    cops_since = cop_buf[(k - lag + jnp.arange(XI_BUFFER - 1)) % XI_BUFFER]
    xi = jnp.where(predict > 0.5, predict_dcm(xi_late, cops_since, lag, dt, b), xi_late)
    return com, com_vel, v_est, xi_now, xi, xi_buf


def remix_dcm(robot, d, xi, com_vel, vel_mix, new_mix, b):
    """``xi`` (3,) [m], estimated with the velocity mix ``vel_mix`` (see
    :func:`estimate_dcm`), as the mix ``new_mix`` would give it: xi + b (new_mix - vel_mix)
    (v_root - v_com), xy only. With a lag (``xi_delay``) the correction is the current
    velocities'. Equal mixes return ``xi`` unchanged."""
    v_root = d.qvel[robot.root_vadr:robot.root_vadr + 2]
    return xi.at[:2].add(b * (new_mix - vel_mix) * (v_root - com_vel[:2]))
