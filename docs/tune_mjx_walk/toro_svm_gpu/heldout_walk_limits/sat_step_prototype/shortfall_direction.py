"""The ankle's shortfall (vrp_cmd - CoP, xy) against the DCM error, from the push to the fall or 0.8 s after it:
the untuned walk and toro_svm_gpu in the held-out gait at 135 and 150 degrees (the paper's law; run from the
repository root: python docs/tune_mjx_walk/toro_svm_gpu/heldout_walk_limits/sat_step_prototype/shortfall_direction.py)."""
import json, numpy as np, jax, jax.numpy as jnp
from dcmjax.sim import mjx_walk_tsc as W
from dcmjax.sim.common import Push
from dcmjax.robots import load_robot
from dcmjax.tune_walk import apply_params
h = load_robot("toro")
b = json.load(open("docs/tune_mjx_walk/toro_svm_gpu/heldout_walk_limits/tuned_sameJ/boundary.json"))["config"]
d0, feet, p0 = W.walk_setup(h, 10, 0.15, 0.7, 0.2, k_xi=3.0)
pt = apply_params(p0, b["params"]["values"])
gait = p0.gen.gait; dt = float(h.mj.opt.timestep)
t_push = gait.single_support_start(3) + 0.25; n = int(round((t_push + 3.0) / dt))
run = jax.jit(lambda q: W.rollout(h, q, jnp.asarray(feet, jnp.float32), n, d0, record=True))  # traced once for all four
for name, p in (("untuned", p0), ("toro_svm_gpu", pt)):
    for deg, J in ((135, 36.0), (150, 32.0)):
        push = Push(jnp.deg2rad(deg), J, t_push, 0.1)
        res, tr = run(p._replace(push=push))
        t = np.asarray(tr.t); k0 = int(t_push / dt)
        tf = float(res.t_fall); k1 = min(len(t), int((tf if np.isfinite(tf) else t_push + 0.8) / dt))
        s = np.asarray(tr.vrp_cmd)[k0:k1, :2] - np.asarray(tr.cop)[k0:k1]
        e = (np.asarray(tr.xi) - np.asarray(tr.xi_ref))[k0:k1, :2]
        sat = np.linalg.norm(s, axis=1) > 5e-3
        print(f"{name:13s} {deg} deg {J} N s fell {bool(res.fallen)} t_fall {tf - t_push:.2f} s after push | saturated {sat.mean():.2f}; "
              f"shortfall mean x {s[:,0].mean()*100:+.1f} y {s[:,1].mean()*100:+.1f} cm (|s| {np.linalg.norm(s,axis=1).mean()*100:.1f}); "
              f"DCM error mean x {e[:,0].mean()*100:+.1f} y {e[:,1].mean()*100:+.1f} cm")
