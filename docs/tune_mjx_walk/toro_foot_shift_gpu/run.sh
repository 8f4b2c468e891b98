#!/usr/bin/env bash
# PREPARED with call.sh, NOT RUN (no GPU run to finish).
# Run from the repository root after call.sh: its logged steps (checkpoint.json, unpacked here from the call's
# tuneJ.tgz) finished on this project's CPU (--finish: none evaluated again; the guard's step chosen) and read by the
# strict validation sweeps, the untuned walk read in the same run: the Fig. 5 setting and the held-out one, each at
# one push time and as push-phase maps at three push times 6 ms apart (--validate-ensemble 3 0.006).
R=docs/tune_mjx_walk/toro_foot_shift_gpu
G=docs/tune_mjx_walk/toro_guard4_gpu
D=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift
python -m experiments.tune --backend mjx-walk --robot toro --steps ${STEPS:-20} --lr 0.03 --float32 --horizon 3.0 \
  --w-dev 0.01 --directions 24 --ladder 0.7 0.85 1.0 1.1 1.2 1.3 --w-worst 4 --max-drop 1.5 --guard-levels 2 --backtracks 3 \
  --gradient smoothed --samples 4 --sigma 0.2 \
  --init-params $D/params.json --tune-replan 0.8015865683555603 --tune-step-vel-mix 0.5880601406097412 --tune-foot-shift 0.01525 \
  --boundary $G/boundary/b_main_results.json \
  --aux-setting 0.6 0.15 0.15 --aux-boundary $G/boundary/b_aux06_results.json --aux-setting 0.8 0.25 0.3 --aux-boundary $G/boundary/b_aux08_results.json \
  --push-jitter 3 0.006 --validate-refine full --validate-ensemble 3 0.006 --finish --no-progress --out $R > $R/finish.log 2>&1
