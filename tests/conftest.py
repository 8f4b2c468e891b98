import os

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", max_examples=60, deadline=None, derandomize=True)
settings.register_profile("dev", max_examples=60, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def walk():
    import dcmjax as d

    gait = d.Gait(t_ss=0.5, t_ds=0.1, com_height=0.9)
    feet = d.straight_walk(10)
    return gait, feet, d.plan_dcm(feet, gait)


@pytest.fixture(scope="session")
def walker():
    """The walking MJX sweep backend of toro, scan plan (CPU, CI-affordable: batch 4): 1 s
    start + the first two steps and 0.5 s after a push in the right stance of step 3."""
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    return MjxWalkSweepBackend(settle=0.5, chunk=4, rollout_plan="scan")


def random_walk(rng: np.random.Generator, n_steps: int):
    """Random footsteps: varying step lengths, widths, turning, yaw; (n_steps+2, 3)."""
    rows = [(0.0, 0.1, 0.0), (0.0, -0.1, 0.0)]
    heading = 0.0
    x, y = 0.0, 0.0
    for k in range(n_steps + 1):
        heading += rng.uniform(-0.3, 0.3)
        x += rng.uniform(-0.05, 0.3) * np.cos(heading)
        y += rng.uniform(-0.05, 0.3) * np.sin(heading)
        side = 1.0 if k % 2 == 0 else -1.0
        w = rng.uniform(0.08, 0.14)
        rows.append((x - side * w * np.sin(heading), y + side * w * np.cos(heading), heading + rng.uniform(-0.2, 0.2)))
    return np.asarray(rows)
