"""Process start of the sweep CLIs: the accelerator's runtime starts in a thread while this
thread imports MuJoCo.

On a GPU, starting CUDA (the PJRT client and the device's first allocation) takes 1-3 s,
and importing ``mujoco.mjx`` (which imports trimesh and scipy) another 1.5-2 s; the two do
not need each other. Measured on one H100 (2026-12-21, ``.gpu/gil.py`` pattern: import jax,
then both): 2.66 s one after the other, 1.73 s side by side. dcmjax creates arrays when it
is imported, so this runs before the first ``import dcmjax``; the compilation cache must be
configured first (jax reads that setting at its first compilation)."""

from __future__ import annotations

import os
import threading


def use_deterministic_ops() -> None:
    """Add ``--xla_gpu_deterministic_ops=true`` to ``XLA_FLAGS`` (once), before the backend
    starts: XLA reads its flags then. Without it a GPU's MJX rollouts differ from run to run in
    the last bits (atomics), which near a fall moves a sweep's cell by 1 N s (3-5 of 48 cells
    between two warm runs on one H200, 2026-12-22); with it the runs agree, at about half the
    rollout rate. No effect on a CPU."""
    flag = "--xla_gpu_deterministic_ops=true"
    if flag not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()


def start_device(with_mujoco: bool, deterministic: bool = False) -> threading.Thread:
    """Start the default backend in a daemon thread (no compilation: one small
    ``device_put``); import ``mujoco.mjx`` here meanwhile when ``with_mujoco``. Returns the
    thread (callers need not join it: jax serialises backend start-up under its lock).
    ``deterministic``: :func:`use_deterministic_ops` first."""
    if deterministic:
        use_deterministic_ops()
    import jax
    import numpy as np

    th = threading.Thread(target=lambda: jax.device_put(np.zeros(())).block_until_ready(), daemon=True)
    th.start()
    if with_mujoco:
        from mujoco import mjx  # noqa: F401
    return th


def exit_now(code: int = 0) -> None:
    """End a CLI process once its results are written: flush, then ``os._exit``, skipping the
    interpreter's and the accelerator runtime's teardown. On one H100 (2026-12-24,
    ``docs/gpu/h100_2026-12-24_c/``) a cold MJX sweep's process ran 0.9-1.7 s past its last
    line (the CPU: 0.2 s). Only for a ``__main__`` that has nothing left to do: every file is
    closed, no thread is running."""
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
