"""Throughput of the full-body MJX humanoid: raw physics, physics + controller, CPU MuJoCo.

Prints, in one run:
  * raw MJX physics steps/s (zero ctrl; jit(vmap) over the batch inside a lax.scan of
    ``--steps`` physics steps) at each batch size;
  * steps/s of the production loop with the standing balance controller, push and fall
    detection in it (``dcmjax.sim.mjx_humanoid.rollout``), and the ratio controller/raw;
  * steps/s of the whole walking loop: DCM generator (plan, push and stumble recovery,
    eq. (10)) + task-space controller + push + fall detection, as the sweep runs it
    (``MjxWalkSweepBackend``, ``--walk-settle`` s after the push), next to raw physics of
    the same batch and number of steps measured right after it, and their ratio;
  * the CPU MuJoCo (C) physics-only baseline of the same model: ``mujoco.rollout.rollout``
    with ``os.cpu_count()`` threads (or a plain ``mj_step`` loop over threads if that
    module is missing);
  * unless ``--no-sweep``: the wall time of the Fig. 5 sweep on the walking humanoid,
    24 directions x 2 strategies at 1 N s (``experiments.fig5_polar_sweep --backend mjx``),
    compilation included (a fresh, empty compilation cache and output folder).
Results go to ``--out`` as JSON. The device code is the same on CPU and GPU.

Usage:
    python -m experiments.bench_mjx                 # batches 1024, 4096, 16384 + the sweep (meant for a GPU)
    python -m experiments.bench_mjx --quick         # batches 2, 8, no sweep (CPU smoke run)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp
import numpy as np

from experiments.robot_args import add_robot_args, load


def _timed(f, *args, repeats=2):
    """(first-call seconds incl. compile, best of ``repeats`` later calls [s])."""
    t0 = time.perf_counter()
    jax.block_until_ready(f(*args))
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best


def bench_mjx(h, batch: int, steps: int, repeats: int) -> dict:
    """Raw and controlled MJX steps/s at one batch size."""
    from mujoco import mjx

    from dcmjax.sim.mjx_humanoid import rollout, standing_params
    from dcmjax.sim.mjx_walk_tsc import standing_data

    d0 = standing_data(h)
    dB = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (batch,) + a.shape), d0)
    zero = jnp.zeros(h.mj.nu, d0.qpos.dtype)

    def raw_one(d):
        def body(d, _):
            return mjx.step(h.mx, d.replace(ctrl=zero)), None

        return jax.lax.scan(body, d, None, length=steps)[0].qpos

    raw = jax.jit(jax.vmap(raw_one))
    dtype = d0.qpos.dtype
    params = jax.tree_util.tree_map(lambda a: jnp.full((batch,), a, dtype), standing_params(h))
    ctrl = jax.jit(jax.vmap(lambda p, d: rollout(h, p, steps, d)[0].pelvis_height))
    c_raw, t_raw = _timed(raw, dB, repeats=repeats)
    c_ctl, t_ctl = _timed(ctrl, params, dB, repeats=repeats)
    r = {"batch": batch, "steps": steps,
         "raw_steps_per_s": batch * steps / t_raw, "ctrl_steps_per_s": batch * steps / t_ctl,
         "raw_first_call_s": c_raw, "ctrl_first_call_s": c_ctl}
    r["ratio_ctrl_over_raw"] = r["ctrl_steps_per_s"] / r["raw_steps_per_s"]
    return r


def bench_walk(h, batch: int, settle: float) -> dict:
    """Walking loop (generator + controller) vs raw physics, same batch and step count."""
    from mujoco import mjx

    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    # the scan: the walking loop and the raw physics each one program, as measured since 2026-12-13
    be = MjxWalkSweepBackend(settle=settle, chunk=batch, robot=h, rollout_plan="scan")
    s, d, j = np.ones(batch), np.linspace(0, 2 * np.pi, batch), np.full(batch, 10.0)
    t0 = time.perf_counter()
    be.evaluate(s, d, j)
    t1 = time.perf_counter()
    be.evaluate(s, d, j * 1.1)
    t_walk = time.perf_counter() - t1
    h, n = be.h, be.n_ticks
    dB = jax.vmap(lambda _: be.d0)(jnp.arange(batch))
    raw = jax.jit(jax.vmap(lambda d: jax.lax.fori_loop(0, n, lambda i, x: mjx.step(h.mx, x), d).qpos))
    _, t_raw = _timed(raw, dB, repeats=1)
    r = {"batch": batch, "steps": n, "walk_steps_per_s": batch * n / t_walk, "raw_steps_per_s": batch * n / t_raw,
         "walk_first_call_s": t1 - t0}
    r["ratio_walk_over_raw"] = r["walk_steps_per_s"] / r["raw_steps_per_s"]
    return r


def bench_sweep(directions: int = 24, out: str | None = None, robot: str = "toro", mjcf: str | None = None) -> dict:
    """Wall time of the MJX Fig. 5 sweep (both strategies, 1 N s), compile included.
    ``out``: keep the sweep's results there (it must not hold an earlier sweep)."""
    import tempfile

    from experiments import fig5_polar_sweep

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "fig5") if out is None else out
        if os.path.exists(os.path.join(out, "cells.jsonl")):
            raise ValueError(f"--sweep-out: {out} holds an earlier sweep (it would resume, not be timed)")
        os.environ["DCMJAX_JAX_CACHE"] = os.path.join(tmp, "jax_cache")  # cold: nothing compiled yet
        t0 = time.perf_counter()
        doc = fig5_polar_sweep.main(["--backend", "mjx", "--directions", str(directions), "--out", out,
                                     "--no-progress", "--robot", robot] + (["--mjcf", mjcf] if mjcf else []))
        wall = time.perf_counter() - t0
    return {"directions": directions, "strategies": 2, "resolution_ns": 1.0, "wall_s": wall,
            "max_push_ns": doc["max_push_ns"], "directions_deg": doc["directions_deg"]}


def bench_mujoco_c(m, batch: int, steps: int, key: int = 0) -> dict:
    """CPU MuJoCo physics-only steps/s (zero ctrl) from keyframe ``key``."""
    import mujoco

    threads = os.cpu_count() or 1
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    try:
        from mujoco import rollout as mj_rollout

        state = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, state, spec)
        init = np.tile(state, (batch, 1))
        control = np.zeros((batch, steps, m.nu))
        datas = [mujoco.MjData(m) for _ in range(threads)]
        mj_rollout.rollout(m, datas, init, control)  # warm-up (thread pool)
        t0 = time.perf_counter()
        mj_rollout.rollout(m, datas, init, control)
        wall = time.perf_counter() - t0
        how = "mujoco.rollout.rollout"
    except ImportError:
        from concurrent.futures import ThreadPoolExecutor

        def work(n):
            dd = mujoco.MjData(m)
            for _ in range(n):
                mujoco.mj_resetDataKeyframe(m, dd, m.key("stand").id)
                for _ in range(steps):
                    mujoco.mj_step(m, dd)

        per = [batch // threads + (i < batch % threads) for i in range(threads)]
        t0 = time.perf_counter()
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(work, per))
        wall = time.perf_counter() - t0
        how = "mj_step loop over threads"
    return {"batch": batch, "steps": steps, "threads": threads, "method": how, "steps_per_s": batch * steps / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small batches (2, 8) for a CPU smoke run")
    ap.add_argument("--batches", type=int, nargs="+", default=None)
    ap.add_argument("--steps", type=int, default=100, help="physics steps per scan")
    ap.add_argument("--repeats", type=int, default=2, help="timed calls after the first (best is kept)")
    ap.add_argument("--c-batch", type=int, default=None, help="rollouts for the CPU MuJoCo baseline")
    ap.add_argument("--walk-settle", type=float, default=0.5, help="walking loop: simulated time after the push [s]")
    ap.add_argument("--no-sweep", action="store_true", help="skip the timed Fig. 5 sweep")
    ap.add_argument("--sweep-out", default=None, help="keep the timed sweep's results.json/csv/polar.png here")
    ap.add_argument("--out", default="out/bench_mjx.json")
    add_robot_args(ap)
    a = ap.parse_args(argv)
    batches = a.batches or ([2, 8] if a.quick else [1024, 4096, 16384])
    c_batch = a.c_batch or (16 if a.quick else 1024)

    try:
        h = load(a)
    except ValueError as e:
        raise SystemExit(f"error: {e}")
    dev = jax.devices()[0]
    info = {"jax": jax.__version__, "backend": jax.default_backend(), "device": str(dev),
            "device_kind": getattr(dev, "device_kind", ""), "cpu_count": os.cpu_count(),
            "host": platform.node(), "dtype": str(jnp.result_type(float)), "timestep": float(h.mj.opt.timestep),
            "robot": h.describe()}
    print(f"device {info['device_kind'] or info['device']} ({info['backend']}), jax {jax.__version__}, "
          f"dtype {info['dtype']}, {a.steps} steps per scan")
    rows = []
    for b in batches:
        r = bench_mjx(h, b, a.steps, a.repeats)
        rows.append(r)
        print(f"batch {b:6d}: raw {r['raw_steps_per_s']:12.0f} steps/s | controller {r['ctrl_steps_per_s']:12.0f} "
              f"steps/s | ratio ctrl/raw {r['ratio_ctrl_over_raw']:.2f} | first calls {r['raw_first_call_s']:.1f} / "
              f"{r['ctrl_first_call_s']:.1f} s", flush=True)
    walks = []
    for b in batches:
        w = bench_walk(h, b, a.walk_settle)
        walks.append(w)
        print(f"batch {b:6d}: walking loop {w['walk_steps_per_s']:12.0f} steps/s | raw {w['raw_steps_per_s']:12.0f} "
              f"steps/s ({w['steps']} steps) | ratio walk/raw {w['ratio_walk_over_raw']:.2f} | first call "
              f"{w['walk_first_call_s']:.1f} s", flush=True)
    import mujoco

    c = bench_mujoco_c(h.mj, c_batch, a.steps, mujoco.mj_name2id(h.mj, mujoco.mjtObj.mjOBJ_KEY, h.file.keyframe))
    print(f"CPU MuJoCo (C), {c['method']}, {c['threads']} threads, batch {c_batch}: {c['steps_per_s']:.0f} steps/s")
    for r in rows:
        r["raw_over_mujoco_c"] = r["raw_steps_per_s"] / c["steps_per_s"]
    best = max(rows, key=lambda r: r["raw_steps_per_s"])
    print(f"best raw MJX / CPU MuJoCo: {best['raw_over_mujoco_c']:.2f} (batch {best['batch']})")
    sweep = None
    if not (a.quick or a.no_sweep):
        sweep = bench_sweep(out=a.sweep_out, robot=a.robot, mjcf=a.mjcf)
        print(f"Fig. 5 sweep on the walking humanoid, 24 directions x 2 strategies at 1 N s, compile included: "
              f"{sweep['wall_s']:.1f} s")
    os.makedirs(os.path.dirname(a.out) or ".", exist_ok=True)
    with open(a.out, "w") as f:
        json.dump({"info": info, "mjx": rows, "walking": walks, "mujoco_c": c, "sweep": sweep}, f, indent=2)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
