"""How much of the walking humanoid's push robustness is owed to a perfect, instant DCM estimate?

    python -m experiments.mjx_estimation_delay --delays 0 0.01 0.02 0.04 --out out/delay.json

Runs the Fig. 5 sweep on the walking MJX humanoid (``MjxWalkSweepBackend``, the paper's
setting, ankle and ankle + stepping, 1 N s) once per delay of the DCM that the generator
sees (``TscParams.xi_delay``: the measured DCM of that many seconds ago goes into the
generator tick, as from an estimator with that lag; the controller's force law still reads
the current state), over ``--directions`` directions (default 4: forward, left, backward,
right). Prints the maxima per delay next to the paper's backward 18 / 36 N s and writes them
to ``--out`` (JSON). About 1 min per delay on 2 CPU cores at 4 directions.
"""

from __future__ import annotations

import argparse
import json
import os
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.01, 0.02, 0.04], help="[s]")
    ap.add_argument("--directions", type=int, default=4)
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--predict", action="store_true",
                    help="compensate the lag (TscParams.xi_predict: eq. (1) integrated over the CoPs since)")
    ap.add_argument("--out", default="out/mjx_estimation_delay.json")
    a = ap.parse_args(argv)
    import jax

    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
    from dcmjax.sim.mjx_walk_tsc import XI_BUFFER
    from dcmjax.sweep import SweepConfig, run_sweep

    rows = []
    for delay in a.delays:
        if not 0.0 <= delay <= (XI_BUFFER - 1) * 0.002:
            raise SystemExit(f"error: delays: each must lie in [0, {(XI_BUFFER - 1) * 0.002:.3f}] s, got {delay}")
        t0 = time.perf_counter()
        be = MjxWalkSweepBackend(chunk=a.chunk, xi_delay=delay, xi_predict=float(a.predict))
        cfg = SweepConfig(directions=a.directions, chunk=a.chunk,
                          coarse_group=4 if jax.default_backend() == "cpu" else 0)
        res = run_sweep(cfg, be)
        row = {"delay_s": delay, "predict": bool(a.predict), "directions_deg": [float(d) for d in res["directions_deg"]],
               "ankle": [float(v) for v in res["ankle"]], "ankle+step": [float(v) for v in res["ankle+step"]],
               "wall_s": time.perf_counter() - t0}
        rows.append(row)
        cells = " | ".join(f"{d:3.0f} deg {an:4.0f} / {st:4.0f}" for d, an, st in
                           zip(row["directions_deg"], row["ankle"], row["ankle+step"]))
        print(f"DCM delay {1000 * delay:4.0f} ms{' (compensated)' if a.predict else ''}: ankle / ankle+step [N s]: {cells}  ({row['wall_s']:.0f} s)", flush=True)
    print("paper (TORO, backward): 18 / 36 N s")
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        json.dump({"device": jax.devices()[0].device_kind, "rows": rows}, f, indent=1)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
