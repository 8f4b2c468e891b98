"""Push sweeps on the *walking* MJX humanoid (:mod:`dcmjax.sim.mjx_walk_tsc`).

Same interface as :class:`dcmjax.sim.lip.LipSweepBackend`: ``evaluate(stepping,
directions, impulses)`` over a batch of cells. The robot walks ``straight_walk(n_steps)``
(0.15 m steps) on the DCM generator with the torque-level task-space controller; the
push acts on the pelvis ``push_time`` s into the single support of the right-stance
step ``push_step``, for ``duration`` s; each rollout runs ``settle`` s past the push
start. A cell **recovers** when the robot has not fallen by then (pelvis height, torso
tilt, a fall-pair contact or a non-finite state, see :mod:`dcmjax.sim.mjx_humanoid`).
Batches are padded to powers of two (``lip.pad_size``) so a few compiled shapes serve all,
and sharded over ``mesh`` (default: all local devices, :mod:`dcmjax.shard`) as the LIP
backend's are; on one device nothing changes.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .common import Push, check_push_setting, evaluate_in_chunks
from .lip import pad_size


class MjxWalkSweepBackend:
    def __init__(self, n_steps: int = 10, push_step: int = 3, push_time: float = 0.05, duration: float = 0.1,
                 settle: float = 3.0, chunk: int = 1024, t_ss: float = 0.5, t_ds: float = 0.1, k_xi: float = 3.0,
                 mesh=None, split_batches: bool | None = None, **tsc):
        from .. import shard
        from . import mjx_walk_tsc as W
        from .mjx_humanoid import Humanoid

        self.h = Humanoid.load()
        # tsc: TscParams overrides, e.g. xi_delay=0.01
        self.d0, feet, self.params = W.walk_setup(self.h, n_steps, 0.15, t_ss, t_ds, k_xi=k_xi, **tsc)
        check_push_setting(feet, push_step, push_time, t_ss, duration, settle)
        gait = self.params.gen.gait
        dt = float(self.h.mj.opt.timestep)
        self.t_push = gait.single_support_start(push_step) + push_time
        self.n_ticks = int(round((self.t_push + settle) / dt))
        self.duration = duration
        self.feet = jnp.asarray(feet, self.d0.qpos.dtype)
        self.chunk = int(chunk)
        self.split_batches = jax.default_backend() == "cpu" if split_batches is None else bool(split_batches)
        self._run = shard.shard_batch(jax.vmap(self._one), mesh, in_axes=(0, 0, 0))
        self._W = W

    def _one(self, stepping, direction, impulse):
        dtype = self.d0.qpos.dtype
        p = self.params._replace(gen=self.params.gen._replace(stepping=stepping),
                                 push=Push(direction, impulse, jnp.asarray(self.t_push, dtype), jnp.asarray(self.duration, dtype)))
        res, _ = self._W.rollout(self.h, p, self.feet, self.n_ticks, self.d0, record=False)
        return res

    def evaluate(self, stepping, directions, impulses) -> dict:
        from .. import shard

        dtype = self.d0.qpos.dtype
        feet = np.asarray(self.feet)[None, :, :2]

        def run_chunk(st, di, im, k):
            cast = lambda a: jnp.asarray(a, dtype)
            r = self._run(cast(st), cast(di), cast(im))
            change = np.linalg.norm(np.asarray(r.footsteps)[:, :, :2] - feet, axis=-1)
            return {"recovered": ~np.asarray(r.fallen)[:k], "t_fall": np.asarray(r.t_fall)[:k] - self.t_push,
                    "max_xi_error": np.asarray(r.xi_err_max)[:k], "max_footstep_change": change.max(axis=1)[:k]}

        size = lambda k: shard.round_up(pad_size(k, self.chunk, smallest=16), self._run.n_devices)
        split = 16 if self.split_batches else 0  # see LipSweepBackend
        return evaluate_in_chunks(run_chunk, (stepping, directions, impulses), self.chunk, size, split)

    @classmethod
    def from_args(cls, a):
        """From the namespace of ``experiments.fig5_polar_sweep``."""
        return cls(push_step=a.push_step, push_time=a.push_time, duration=a.push_duration, settle=a.settle,
                   chunk=a.chunk, t_ss=a.t_ss, t_ds=a.t_ds, k_xi=a.k_xi,
                   split_batches=False if getattr(a, "pad_batches", False) else None)
