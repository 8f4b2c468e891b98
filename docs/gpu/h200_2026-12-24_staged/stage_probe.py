"""GPU probe: do separately jitted stages of mjx.step compile in parallel threads?"""
import time, sys, threading, resource
cpu = lambda: (lambda r: r.ru_utime + r.ru_stime)(resource.getrusage(resource.RUSAGE_SELF))
import jax, jax.numpy as jnp
from mujoco import mjx
from mujoco.mjx._src import forward as F, solver
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
b = MjxWalkSweepBackend(robot="toro")
m = b.h.mx
n = int(sys.argv[1]) if len(sys.argv) > 1 else 432
d0 = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), b.d0)
print(jax.devices(), "batch", n, flush=True)
def vel(d):
    d = F.fwd_velocity(m, d); d = F.fwd_actuation(m, d); return F.fwd_acceleration(m, d)
stages = dict(pos=lambda d: F.fwd_position(m, d), vel=vel, solve=lambda d: solver.solve(m, d),
              integ=lambda d: F.euler(m, d))
def low(f): return jax.jit(jax.vmap(f)).lower(d0)
def timed_compile(lo, name, res):
    t0 = time.perf_counter(); lo.compile(); res[name] = time.perf_counter() - t0
# 1 the whole step, cold
res = {}
lo = low(lambda d: mjx.step(m, d)); c0 = cpu(); timed_compile(lo, "whole", res); print("whole step compile", round(res["whole"], 2), "cpu s", round(cpu() - c0, 2), flush=True)
# 2 stages one after another (fresh lowering each: nothing cached in-process for new modules)
los = {k: low(f) for k, f in stages.items()}
t0 = time.perf_counter()
for k, l in los.items(): timed_compile(l, k, res)
print("stages sequential", {k: round(res[k], 2) for k in stages}, "sum", round(time.perf_counter() - t0, 2), flush=True)
# 3 the same stages in threads (perturb the function so that modules are new: add a tiny different constant)
def shifted(f, c): return lambda d: f(d.replace(time=d.time + c))
los = {k: low(shifted(f, 1e-3)) for k, f in stages.items()}
r2 = {}; t0 = time.perf_counter(); c0 = cpu()
th = [threading.Thread(target=timed_compile, args=(l, k, r2)) for k, l in los.items()]
[t.start() for t in th]; [t.join() for t in th]
print("stages in 4 threads", {k: round(r2[k], 2) for k in stages}, "wall", round(time.perf_counter() - t0, 2), "cpu s", round(cpu() - c0, 2), flush=True)
# 4 two whole steps in two threads vs one
los = [low(shifted(lambda d: mjx.step(m, d), c)) for c in (2e-3, 3e-3)]
r3 = {}; t0 = time.perf_counter()
th = [threading.Thread(target=timed_compile, args=(l, i, r3)) for i, l in enumerate(los)]
[t.start() for t in th]; [t.join() for t in th]
print("two whole steps in 2 threads", {k: round(v, 2) for k, v in r3.items()}, "wall", round(time.perf_counter() - t0, 2), flush=True)
