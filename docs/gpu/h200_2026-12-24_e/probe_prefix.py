"""Probe: how far apart a GPU's rows of one strategy are at the kept push-free tick (they run the same inputs;
a GPU's atomics let them differ). Toro, staged, batch 432, the Fig. 5 push time: per state leaf, the largest
|row - row 0| against the leaf's scale (max |row 0|), and which leaves differ at all."""
import os, sys, time
import numpy as np
import jax
from dcmjax.aot import to_device
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

b = MjxWalkSweepBackend(rollout_plan="staged", settle=float(os.environ.get("SETTLE", "3.0")))
run = b._run
n = int(os.environ.get("BATCH", "432"))
rng = np.random.default_rng(0)
cols = (np.repeat([0.0, 1.0], n // 2), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 40, n))
dtype = b.d0.qpos.dtype
got = {}
orig = run._capture
def cap(state, k0, keys, store, layout):
    got["host"], got["keys"], got["k0"] = jax.device_get(state), np.asarray(keys), k0
    return orig(state, k0, keys, store, layout)
run._capture = cap
t = time.perf_counter()
b.evaluate(*cols)
print(f"first call {time.perf_counter() - t:.1f} s, refused {run.prefix_disagreed}, k0 {got['k0']}")
params = to_device(b.params, dtype)
cells = jax.device_put(np.stack([np.asarray(c, np.float32) for c in cols + (np.full(n, b.t_push),)], 1))
pk, sk, shape = run._layouts(params, cells)
paths = [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(shape)[0]]
host, keys = got["host"], got["keys"]
for g in sorted(set(keys.tolist())):
    idx = np.flatnonzero(keys == g)
    rows = []
    for path, (name, off, shp) in zip(paths, sk.slots):
        size = int(np.prod(shp, dtype=int))
        a = host[name][idx, off:off + size].astype(np.float64)
        if a.size == 0:
            continue
        fin = np.isfinite(a[:1])
        d = np.max(np.abs(np.where(fin, a - a[:1], 0.0)))
        scale = np.max(np.abs(np.where(fin, a[:1], 0.0)))
        same = float(np.mean(np.all(a == a[:1], axis=1)))
        rows.append((d / max(scale, 1e-12), d, scale, same, path, name))
    rows.sort(reverse=True)
    print(f"strategy {g}: {len(idx)} rows; leaves differing at all: {sum(r[1] > 0 for r in rows)} of {len(rows)}")
    for r in rows[:25]:
        print(f"  rel {r[0]:9.2e}  |d| {r[1]:9.2e}  scale {r[2]:9.2e}  rows equal to row 0 {r[3]:5.2f}  {r[5]:7} {r[4]}")
    for r in rows:
        if any(k in r[4] for k in ("qpos", "qvel")) and "carry" in r[4]:
            print(f"  * rel {r[0]:9.2e}  |d| {r[1]:9.2e}  scale {r[2]:9.2e}  {r[4]}")
