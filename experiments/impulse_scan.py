"""Every impulse of a range in one push direction, in one batch: is recovery monotone there?

    python -m experiments.impulse_scan --backend mjx --direction 45 --impulses 18 34 1
    python -m experiments.impulse_scan --backend lip --direction 0 --impulses 20 40 2 --strategy ankle

The Fig. 5 sweep bisects each direction's bracket, which finds the largest recovered impulse
only where recovery is monotone in the impulse (every push below a recovered one recovers).
This command evaluates the whole range ``[START, STOP)`` in steps of ``STEP`` N s on the
sweep's backend and setting (the same options as ``experiments.fig5_polar_sweep``), and
prints one line: ``R`` recovered, ``-`` fell, per impulse, with the first failure and the
largest recovered impulse. Where they disagree, the sweep's number for that direction depends
on the levels its bisection probes.
"""

from __future__ import annotations

import sys

import numpy as np

from experiments.fig5_polar_sweep import build_parser, enable_compilation_cache, make_backend, sweep_config
from experiments.robot_args import resolve


def add_scan_args(ap):
    """The options of one direction's impulse range (this command's, and ``leaf_ablation``'s)."""
    ap.add_argument("--direction", type=float, required=True, help="push direction [deg] (0 forward, 90 left)")
    ap.add_argument("--impulses", type=float, nargs=3, required=True, metavar=("START", "STOP", "STEP"),
                    help="impulses [N s]: START, START + STEP, ... below STOP")
    ap.add_argument("--strategy", default="ankle+step", help="ankle, ankle+step or ankle+step+timing")
    return ap


def parse(argv=None):
    return add_scan_args(build_parser(__doc__)).parse_args(argv)  # the sweep's setting options (--directions, --out, ... unused)


def scan_setup(a):
    """(robot, backend, impulses, strategy value) of the options ``a``: the sweep's backend and
    setting, checked before anything is traced (ValueError naming the option)."""
    from dcmjax.sweep import STRATEGIES

    start, stop, step = a.impulses
    if not (np.all(np.isfinite(a.impulses)) and step > 0 and stop > start >= 0):
        raise ValueError(f"impulses: need 0 <= START < STOP and STEP > 0, got {a.impulses}")
    if not np.isfinite(a.direction):
        raise ValueError(f"direction: must be finite, got {a.direction}")
    if a.strategy not in STRATEGIES:
        raise ValueError(f"strategy: one of {', '.join(STRATEGIES)}, got {a.strategy!r}")
    sweep_config(a, (a.strategy,)).validate()  # the sweep's batch defaults (--chunk, --one-shape)
    robot = resolve(a, default_robot="toro" if a.backend == "mjx" else None)
    enable_compilation_cache()
    return robot, make_backend(a, robot), np.arange(start, stop, step), STRATEGIES[a.strategy]


def scan_outcomes(backend, strategy_value: float, direction_deg: float, impulses) -> dict:
    """The backend's outcome columns (``recovered``, ``t_fall`` [s after the push], ...) at
    each impulse [N s] in one direction, one batched call."""
    k = len(impulses)
    return backend.evaluate(np.full(k, strategy_value), np.full(k, np.deg2rad(direction_deg)), np.asarray(impulses))


def scan(backend, strategy_value: float, direction_deg: float, impulses) -> np.ndarray:
    """(K,) bool: recovered at each impulse [N s], one batched call of ``backend``."""
    return np.asarray(scan_outcomes(backend, strategy_value, direction_deg, impulses)["recovered"], bool)


def strict_reading(impulses, recovered) -> float:
    """What a strict sweep (``--refine full``) reads over this range: the largest impulse [N s]
    below the first fall (the impulses ascending); the first impulse less one step if that one
    already falls, the last if none does."""
    imp, ok = np.asarray(impulses, float), np.asarray(recovered, bool)
    if ok.all():
        return float(imp[-1])
    k = int(np.argmin(ok))
    return float(imp[k - 1]) if k > 0 else float(imp[0] - (imp[1] - imp[0] if len(imp) > 1 else 1.0))


def main(argv=None):
    a = parse(argv)
    try:
        robot, backend, impulses, strategy = scan_setup(a)
    except ValueError as e:
        sys.exit(f"error: {e}")
    ok = scan(backend, strategy, a.direction, impulses)
    fails = impulses[~ok]
    first_fail = float(fails[0]) if len(fails) else None
    largest = float(impulses[ok].max()) if ok.any() else None
    print(f"{a.backend} {a.strategy} at {a.direction:g} deg: " + " ".join(f"{j:g}:{'R' if r else '-'}"
                                                                        for j, r in zip(impulses, ok)))
    print(f"first failure {first_fail} N s, largest recovered {largest} N s; "
          f"{'monotone' if first_fail is None or largest is None or largest < first_fail else 'NOT monotone'} "
          f"over this range")
    return impulses, ok


if __name__ == "__main__":
    main()
