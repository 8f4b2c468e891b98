"""Which of the two DCM velocity mixes (the tracking law's ``vel_mix``, the stepping law's
``step_vel_mix``) costs toro's 285 degrees: impulse scans (strict reading within the range) of the
walking MJX robot, the leaf ablation's machinery (``experiments.leaf_ablation``) with these variants:

* at the untuned walk (285 degrees): the two mixes moved to the tuned 0.58 one at a time and together;
* at ``toro_guard4_gpu``'s tuned point (285 and the directions it gains most): the tracking mix put
  back to 0.5 with the stepping mix kept at the tuned 0.58, and the stepping mix alone put back.

    python docs/tune_mjx_walk/toro_svm_gpu/mix_scans.py > docs/tune_mjx_walk/toro_svm_gpu/mix_scans.txt
"""
from dcmjax.robots import load_robot
from dcmjax.walk_params import export_params, from_params, load_params_for
from experiments.impulse_scan import scan_setup
from experiments.leaf_ablation import parse, run_ablation

RUN = "docs/tune_mjx_walk/toro_guard4_gpu/run/result.json"
robot = load_robot("toro")
tuned = load_params_for(RUN, robot, "run")
untuned = {**export_params(from_params(robot), robot), "replan": 0.0}
mix = tuned["vel_mix"]  # 0.580
scans = [
    (285, (16, 27, 1), {"untuned": untuned, "tuned": tuned,
                        "untuned, step_vel_mix .58": {**untuned, "step_vel_mix": mix},
                        "untuned, vel_mix .58 alone": {**untuned, "vel_mix": mix, "step_vel_mix": 0.5},
                        "untuned, both .58": {**untuned, "vel_mix": mix}}),
]
at_tuned = {"untuned": untuned, "tuned": tuned,
            "tuned, vel_mix .5, step .58": {**tuned, "vel_mix": 0.5, "step_vel_mix": mix},
            "tuned, step_vel_mix .5": {**tuned, "step_vel_mix": 0.5}}
scans += [(285, (16, 29, 1), at_tuned), (45, (18, 31, 1), at_tuned), (165, (38, 51, 1), at_tuned),
          (195, (38, 51, 1), at_tuned), (30, (24, 37, 1), at_tuned)]
for direction, (lo, hi, step), variants in scans:
    a = parse(["--run", RUN, "--direction", str(direction), "--impulses", str(lo), str(hi), str(step)])
    _, backend, imp, strategy = scan_setup(a)
    print(f"\n{direction} deg, impulses {imp.tolist()} N s (each cell: ok, or the fall time [s after the push]; "
          "last: the strict reading in the range)", flush=True)
    run_ablation(backend, variants, a.direction, imp, strategy, progress=lambda s: print(s, flush=True))
