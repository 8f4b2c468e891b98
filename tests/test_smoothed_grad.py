"""The antithetic estimate of the smoothed objective's gradient (dcmjax.smoothed_grad)."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dcmjax.smoothed_grad import smoothed_value_and_grad

NAMES = ("a", "b", "c")


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_quadratic_gradient_is_recovered(seed):
    """For a quadratic the smoothed gradient is the gradient; the estimate converges to it."""
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(3, 3))
    hess, lin = m @ m.T, rng.normal(size=3)
    theta = dict(zip(NAMES, rng.normal(size=3)))

    def value(th):
        v = jnp.stack([th[k] for k in NAMES])
        return 0.5 * v @ jnp.asarray(hess) @ v + jnp.asarray(lin) @ v, {"v": v}

    vg = smoothed_value_and_grad(value, NAMES, jnp.float64, sigma=0.3, samples=20000, seed=seed)
    loss, g, aux = vg(theta)
    v = np.array([theta[k] for k in NAMES])
    want = hess @ v + lin
    np.testing.assert_allclose(float(loss), 0.5 * v @ hess @ v + lin @ v, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(aux["v"]), v, rtol=1e-12)
    got = np.array([float(g[k]) for k in NAMES])
    assert np.linalg.norm(got - want) < 0.05 * np.linalg.norm(want) + 1e-9


def test_a_step_has_the_gradient_of_its_smoothed_version_and_estimates_repeat():
    """L = 1[a > 0] has derivative 0 wherever it has one; smoothed at sigma it is
    Phi(a / sigma), whose derivative phi(a / sigma) / sigma the estimate finds. A given theta
    always gets the same estimate (resumed runs repeat), another theta other samples."""
    sigma = 0.2
    value = lambda th: ((th["a"] > 0).astype(jnp.float64) + 0.0 * th["b"] + 0.0 * th["c"], {})
    vg = smoothed_value_and_grad(value, NAMES, jnp.float64, sigma=sigma, samples=40000, seed=1)
    for a in (-0.15, 0.0, 0.1):
        _, g, _ = vg({"a": a, "b": 0.3, "c": -1.0})
        want = math.exp(-0.5 * (a / sigma) ** 2) / math.sqrt(2 * math.pi) / sigma
        assert abs(float(g["a"]) - want) < 0.05 * want, (a, float(g["a"]), want)
        assert abs(float(g["b"])) < 0.05 * want and abs(float(g["c"])) < 0.05 * want
    small = smoothed_value_and_grad(value, NAMES, jnp.float64, sigma=sigma, samples=4, seed=1)
    th = {"a": 0.05, "b": 0.3, "c": -1.0}
    assert small(th)[1] == small(dict(th))[1]
    assert small(th)[1] != small({**th, "b": 0.31})[1]


def test_bad_settings_name_the_field():
    value = lambda th: (th["a"], {})
    with pytest.raises(ValueError, match="sigma"):
        smoothed_value_and_grad(value, NAMES, jnp.float64, sigma=0.0)
    with pytest.raises(ValueError, match="samples"):
        smoothed_value_and_grad(value, NAMES, jnp.float64, samples=0)


def test_tuner_cli_names_a_bad_smoothing_setting_before_loading_the_robot(tmp_path):
    from experiments import tune

    for flag, value, name in (("--sigma", "-0.1", "sigma"), ("--samples", "0", "samples")):
        with pytest.raises(SystemExit, match=name):
            tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", flag, value, "--out", str(tmp_path)])
