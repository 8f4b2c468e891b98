"""experiments.walk_limits: which step limit a footstep sits on agrees with the library's
clipping (dcmjax.push.limit_footstep), and the fall-cause reading."""

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dcmjax.push import StepLimits, limit_footstep
from experiments.walk_limits import STEP_TOL, fall_cause, main, step_limits_hit

LIMITS = (0.20, 0.15, 0.18, 0.20)


@given(dx=st.floats(-0.6, 0.6), dy=st.floats(-0.7, 0.7), yaw=st.floats(-math.pi, math.pi),
       left=st.booleans())
def test_a_clipped_footstep_sits_on_the_limit_that_clipped_it(dx, dy, yaw, left):
    stance = np.array([0.3, -0.1, yaw])
    rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    side = 1.0 if left else -1.0
    planned = stance[:2] + rot @ np.array([0.15, side * 0.2])  # the side the step keeps
    wanted = stance[:2] + rot @ np.array([dx, dy])
    clipped = np.asarray(limit_footstep(jnp.asarray(wanted), jnp.asarray(stance), StepLimits(*LIMITS),
                                        jnp.asarray(planned)))
    hit = step_limits_hit(clipped, stance, LIMITS, planned)
    lateral = side * dy
    assert ("x" in hit) == (abs(dx) >= 0.20 - STEP_TOL)
    assert ("y" in hit) == (lateral >= 0.35 - STEP_TOL)
    assert ("width" in hit) == (lateral <= 0.18 + STEP_TOL)
    inside = abs(dx) < 0.20 - STEP_TOL and 0.18 + STEP_TOL < lateral < 0.35 - STEP_TOL
    assert (hit == []) == inside
    if inside:  # untouched by the clipping
        np.testing.assert_allclose(clipped, wanted, atol=1e-9)


def test_fall_cause_names_the_criterion_at_its_threshold():
    assert fall_cause(0.605, 0.2, root_min=0.6, tilt_max=0.8) == "root"
    assert fall_cause(0.80, 0.78, root_min=0.6, tilt_max=0.8) == "tilt"
    assert fall_cause(0.80, 0.30, root_min=0.6, tilt_max=0.8) == "contact"


def test_a_sweep_that_is_not_walking_is_refused_naming_boundary(tmp_path):
    import jax

    x64 = jax.config.jax_enable_x64
    f = tmp_path / "results.json"
    f.write_text('{"config": {"backend": "lip", "resolution": 1.0}, "directions_deg": [0],'
                 ' "max_push_ns": {"ankle+step": [20]}}')
    with pytest.raises(SystemExit, match="boundary: .* is not a walking MJX sweep"):
        main(["--boundary", str(f), "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit, match="boundary: cannot read"):
        main(["--boundary", str(tmp_path / "missing.json"), "--out", str(tmp_path / "o")])
    with pytest.raises(SystemExit, match="window: must be > 0"):
        main(["--window", "0", "--out", str(tmp_path / "o")])
    assert jax.config.jax_enable_x64 == x64  # refused before anything was set up
