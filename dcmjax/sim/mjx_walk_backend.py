"""Push sweeps on the *walking* MJX humanoid (:mod:`dcmjax.sim.mjx_walk_tsc`).

Same interface as :class:`dcmjax.sim.lip.LipSweepBackend`: ``evaluate(stepping,
directions, impulses)`` over a batch of cells. The robot walks ``straight_walk(n_steps)``
(the robot's step length) on the DCM generator with the torque-level task-space controller; the
push acts on the pelvis ``push_time`` s into the single support of the right-stance
step ``push_step``, for ``duration`` s; each rollout runs ``settle`` s past the push
start. A cell **recovers** when the robot has not fallen by then (pelvis height, torso
tilt, a floor contact off the feet or a non-finite state, see :mod:`dcmjax.wbc.kinematics`).
Batches are padded to powers of two (``lip.pad_size``; on a CPU cut into pieces of 16
first, :func:`dcmjax.sim.common.split_pieces`) so few compiled shapes serve all,
and sharded over ``mesh`` (default: all local devices, :mod:`dcmjax.shard`) as the LIP
backend's are; on one device nothing changes.

The strategy column decodes as the LIP backend's (:func:`dcmjax.sim.lip.strategy_params`):
0 ankle, 1 ankle + stepping, 2 ankle + stepping + step-timing adaptation (in ``timing_limits``,
:class:`dcmjax.TimingLimits`). Timed cells run a rollout of their own (a generator state
that carries the step durations); the others run exactly the rollout they always had.
"""

from __future__ import annotations

import functools
import threading

import jax
import jax.numpy as jnp
import numpy as np

from ..aot import to_device
from ..timing import limits_from_option
from .common import Push, check_push_setting, evaluate_by_timing, largest_ss_change
from .lip import pad_size


class MjxWalkSweepBackend:
    supports_timing = True  # the ``ankle+step+timing`` strategy (column value 2)

    def __init__(self, n_steps: int = 10, push_step: int = 3, push_time: float = 0.05, duration: float = 0.1,
                 settle: float = 3.0, chunk: int = 1024, t_ss: float | None = None, t_ds: float | None = None,
                 k_xi: float | None = None, mesh=None, split_batches: bool | None = None, robot="toro",
                 step_length: float | None = None, params=None, one_shape: bool = False, push_times=None,
                 timing_limits=None, rollout_plan: str | None = None, **tsc):
        from .. import shard
        from ..aot import value_digest
        from ..robots import load_robot
        from . import mjx_walk_tsc as W
        from . import staged

        self.rollout_plan = staged.check_plan(rollout_plan)

        self.h = load_robot(robot)
        # tsc: TscParams overrides, e.g. xi_delay=0.01; params: a whole TscParams (tuned)
        self.d0, feet, self.params = W.walk_setup(self.h, n_steps, step_length, t_ss, t_ds, k_xi=k_xi, **tsc)
        if params is not None:
            self.params = params
        if timing_limits is not None:
            self.params = self.params._replace(gen=self.params.gen._replace(timing_limits=timing_limits))
        gait = self.params.gen.gait
        # push_times: every push time a later evaluate(..., push_times) may ask for (the run
        # lasts until the latest push + settle; each cell counts falls within its own window)
        times = [push_time] + ([] if push_times is None else [float(t) for t in push_times])
        for t in times:
            check_push_setting(feet, push_step, t, float(gait.t_ss), duration, settle, float(gait.t_ds))
        dt = float(self.h.mj.opt.timestep)
        self.t_ss0 = gait.single_support_start(push_step)
        self.t_push = self.t_ss0 + push_time
        self.n_ticks = int(round((self.t_ss0 + max(times) + settle) / dt))
        self.duration, self.settle = duration, float(settle)
        self.feet = to_device(feet, self.d0.qpos.dtype)
        self.chunk = int(chunk)
        self.one_shape = bool(one_shape)  # pad every call to ``chunk``: one compiled shape
        self.split_batches = jax.default_backend() == "cpu" if split_batches is None else bool(split_batches)
        # the parameters are an argument, so one program serves every parameter set (a tuner's
        # before / after sweeps, --params, --replan); what _one closes over is baked into the
        # program: the key of its exported programs
        key = value_digest(self.h.digest(), self.feet, self.d0, (self.n_ticks, self.duration))
        self._W = W
        if self.rollout_plan == "staged":  # separately compiled stages, compiled side by side (dcmjax.sim.staged)
            mesh = shard.batch_mesh() if mesh is None else mesh
            physics = staged.physics_stages(self.h.mx)
            # set once the first call's programs are traced: host work beside the sweep (the CLI's
            # bounds) waits for it instead of taking Python's time from the tracing
            self.traced = threading.Event()
            self._run, self._run_timed = (
                staged.StagedBatch(functools.partial(self._program, timed=timed), physics, self.n_ticks, mesh, key,
                                   "mjx-walk-staged" + ("-timed" if timed else ""), traced=self.traced,
                                   prefix=self._prefix)
                for timed in (False, True))
        else:
            axes = (None, 0, 0, 0, 0)
            self._run = shard.shard_batch(jax.vmap(self._one, in_axes=axes), mesh, in_axes=axes, export_key=key,
                                          name="mjx-walk")
            self._run_timed = shard.shard_batch(jax.vmap(functools.partial(self._one, timed=True), in_axes=axes),
                                                mesh, in_axes=axes, export_key=key, name="mjx-walk-timed")

    def prefix_summary(self) -> dict:
        """What the staged plan's kept push-free prefixes saved: ``prefix_ticks_skipped``
        (summed over rows' batches: ticks a call did not run) and ``prefix_refused`` (keys
        whose rows disagreed at the kept tick); empty for the scan plan."""
        if self.rollout_plan != "staged":
            return {}
        runs = (self._run, self._run_timed)
        return {"prefix_ticks_skipped": sum(r.prefix_ticks_skipped for r in runs),
                "prefix_refused": sum(r.prefix_disagreed for r in runs)}

    def _prefix(self, cols):
        """For the staged plan (:class:`dcmjax.sim.staged.StagedBatch`): cells of one strategy
        run the same ticks until the earliest push of the call begins (the push is the only
        other input, zero before its start; cells without one, the batch's padding among
        them, walk unpushed throughout); one tick of margin for the float clock."""
        pushed, keys = cols[:, 2] > 0, [float(v) for v in cols[:, 0]]
        if not pushed.any():
            return self.n_ticks, keys
        return int(np.floor(np.min(cols[pushed, 3]) / float(self.h.mj.opt.timestep))) - 1, keys

    def _cell_params(self, params, strategy, direction, impulse, t_push, timed):
        """``params`` (:class:`TscParams`) of one cell: ``strategy`` v -> stepping = min(v, 1),
        timing on where v > 1.5; the push."""
        dtype = self.d0.qpos.dtype
        v = jnp.asarray(strategy)
        gen = params.gen._replace(stepping=jnp.minimum(v, 1.0) if timed else v,
                                  timing=jnp.where(v > 1.5, 1.0, 0.0).astype(v.dtype) if timed else 0.0)
        return params._replace(gen=gen, push=Push(direction, impulse, t_push, jnp.asarray(self.duration, dtype)))

    def _one(self, params, strategy, direction, impulse, t_push, timed=False):
        """The :class:`TscResult` of one cell (:meth:`_cell_params`), the walk as a scan."""
        p = self._cell_params(params, strategy, direction, impulse, t_push, timed)
        return self._W.rollout(self.h, p, self.feet, self.n_ticks, self.d0, record=False, timed=timed)[0]

    def _program(self, params, strategy, direction, impulse, t_push, timed=False):
        """The :class:`WalkProgram` of one cell, for the staged plan."""
        p = self._cell_params(params, strategy, direction, impulse, t_push, timed)
        return self._W.walk_program(self.h, p, self.feet, self.n_ticks, self.d0, record=False, timed=timed)

    def evaluate(self, stepping, directions, impulses, push_times=None) -> dict:
        """(B,) columns; ``push_times`` [s into the pushed single support] default to
        ``push_time``. A cell recovers when the robot has not fallen within ``settle`` s of
        its push start; ``t_fall`` is relative to it."""
        from .. import shard

        dtype = self.d0.qpos.dtype
        feet = np.asarray(self.feet)[None, :, :2]
        t_abs = np.full(len(directions), self.t_push) if push_times is None else self.t_ss0 + np.asarray(push_times)

        params = to_device(self.params, dtype)

        def run_chunk(run, with_timing, st, di, im, tp, k):
            r = run(params, *to_device((st, di, im, tp), dtype))
            change = np.linalg.norm(np.asarray(r.footsteps)[:, :, :2] - feet, axis=-1)
            t_fall = np.asarray(r.t_fall)[:k] - tp[:k]
            out = {"recovered": ~(t_fall < self.settle), "t_fall": np.where(t_fall < self.settle, t_fall, np.inf),
                   "max_xi_error": np.asarray(r.xi_err_max)[:k], "max_footstep_change": change.max(axis=1)[:k]}
            if with_timing:
                out["ss_change"] = largest_ss_change(r.ss_change, k)
            return out

        size = lambda k: shard.round_up(self.chunk if self.one_shape else pad_size(k, self.chunk, smallest=16),
                                        self._run.n_devices)
        split = 16 if self.split_batches and not self.one_shape else 0  # see LipSweepBackend
        columns = [np.asarray(c, float) for c in (stepping, directions, impulses, t_abs)]
        return evaluate_by_timing(run_chunk, self._run, self._run_timed, columns, self.chunk, size, split)

    @classmethod
    def from_args(cls, a, robot=None, push_times=None):
        """From the namespace of ``experiments.fig5_polar_sweep`` (``None`` options: the robot's)."""
        return cls(push_step=a.push_step, push_time=a.push_time, duration=a.push_duration, settle=a.settle,
                   chunk=a.chunk, t_ss=a.t_ss, t_ds=a.t_ds, k_xi=a.k_xi, step_length=a.step_length,
                   robot=robot if robot is not None else a.robot,
                   split_batches=False if getattr(a, "pad_batches", False) else None,
                   one_shape=bool(getattr(a, "one_shape", False)), push_times=push_times,
                   timing_limits=limits_from_option(getattr(a, "timing_limits", None)),
                   rollout_plan=getattr(a, "rollout_plan", None),
                   **({} if getattr(a, "stumble", None) is None else {"stumble": float(a.stumble)}))
