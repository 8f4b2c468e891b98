#!/usr/bin/env bash
# The GPU tuning of ../toro_foot_shift_gpu/call.sh (three push times 6 ms apart in the objective) on this project's
# 2-core CPU, as far as it gets (STEPS), then the strict validations with the untuned walk read in the same run.
R=${R:-docs/tune_mjx_walk/toro_foot_shift_jitter_cpu}  # the output folder (../toro_foot_shift_gpu/run.sh names its own)
G=docs/tune_mjx_walk/toro_guard4_gpu
D=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift
python -m experiments.tune --backend mjx-walk --robot toro --steps ${STEPS:-20} --lr 0.03 --float32 --horizon 3.0 \
  --w-dev 0.01 --directions 24 --ladder 0.7 0.85 1.0 1.1 1.2 1.3 --w-worst 4 --max-drop 1.5 --guard-levels 2 --backtracks 3 \
  --gradient smoothed --samples 4 --sigma 0.2 \
  --init-params $D/params.json --tune-replan 0.8015865683555603 --tune-step-vel-mix 0.5880601406097412 --tune-foot-shift 0.01525 \
  --boundary $G/boundary/b_main_results.json \
  --aux-setting 0.6 0.15 0.15 --aux-boundary $G/boundary/b_aux06_results.json --aux-setting 0.8 0.25 0.3 --aux-boundary $G/boundary/b_aux08_results.json \
  --push-jitter 3 0.006 --validate-refine full --validate-ensemble 3 0.006 ${EXTRA:-} --no-progress --out $R > $R/${LOG:-tune.log} 2>&1
