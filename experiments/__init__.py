"""Command-line experiments (``python -m experiments.<name>``).

On a CPU, XLA runs one batched rollout on about one core. Importing this package before
JAX splits the host into one XLA device per core (``--xla_force_host_platform_device_count``),
so the sweeps' batches, which :mod:`dcmjax.shard` lays out over all local devices, use
every core (the LIP Fig. 5 sweep's rollouts: 1.9x on 2 cores, same maxima). It changes
nothing on a GPU (the GPU stays the default device) and nothing where ``XLA_FLAGS``
already sets the count or JAX is already imported. ``DCMJAX_CPU_DEVICES=N`` picks the
count (1: XLA's default).
"""

import os as _os
import sys as _sys


def _cpu_devices() -> int:
    want = _os.environ.get("DCMJAX_CPU_DEVICES", "").strip()
    if want:
        try:
            n = int(want)
        except ValueError:
            raise ValueError(f"DCMJAX_CPU_DEVICES: a positive integer, got {want!r}") from None
        if n < 1:
            raise ValueError(f"DCMJAX_CPU_DEVICES: a positive integer, got {want!r}")
        return n
    try:
        return len(_os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return _os.cpu_count() or 1


def _split_host():
    flags = _os.environ.get("XLA_FLAGS", "")
    if "jax" in _sys.modules or "xla_force_host_platform_device_count" in flags:
        return
    n = _cpu_devices()
    if n > 1:
        _os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}".strip()


_split_host()
