"""Probe: the staged build's serial lowering and its threaded compilations, per program, with start times from
the script's start (cold: an empty compilation cache per process). BATCH rollouts (default 432)."""
import time, os, sys
T0 = time.perf_counter()
os.environ.setdefault("DCMJAX_JAX_CACHE", "/tmp/scratch/cache_%d" % os.getpid())
from experiments.fig5_polar_sweep import enable_compilation_cache
enable_compilation_cache()
from experiments.startup import start_device
start_device(with_mujoco=True)
print(f"imports {time.perf_counter()-T0:.2f}")
import jax, numpy as np
from dcmjax import aot
from dcmjax.sim import staged
log = []
orig_lower, orig_compile = aot.ExportedJit.lower, aot.LoweredProgram.compile
def lower(self, *a):
    t = time.perf_counter(); r = orig_lower(self, *a); log.append((self.name, "lower", t - T0, time.perf_counter() - t)); return r
def comp(self):
    t = time.perf_counter(); r = orig_compile(self); log.append(("?", "compile", t - T0, time.perf_counter() - t)); return r
aot.ExportedJit.lower, aot.LoweredProgram.compile = lower, comp
from dcmjax.aot import to_device
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
from experiments.robot_args import load
import argparse
from experiments.robot_args import add_robot_args
ap = argparse.ArgumentParser(); add_robot_args(ap); a = ap.parse_args(sys.argv[1:])
t = time.perf_counter()
b = MjxWalkSweepBackend(robot=load(a), rollout_plan=os.environ.get("PLAN", "staged"))
print(f"backend {time.perf_counter()-t:.2f}")
n = int(os.environ.get('BATCH', '432'))
dtype = b.d0.qpos.dtype
cells = to_device((np.ones(n), np.linspace(0, 6, n), np.full(n, 10.0), np.full(n, b.t_push)), dtype)
t = time.perf_counter()
print(type(b._run).__name__)
params = to_device(b.params, dtype)
out = b._run(params, *cells); jax.block_until_ready(out)
print(f"first call {time.perf_counter()-t:.2f}")
for r in log: print("%-30s %-8s start %6.2f took %6.2f" % r)
