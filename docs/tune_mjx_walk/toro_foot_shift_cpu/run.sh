# run from the repository root (2026-12-24 07:03-07:46 UTC, this project's 2-core CPU)
python -m experiments.tune --backend mjx-walk --robot toro --steps 4 --lr 0.03 --float32 --horizon 3.0 \
  --w-dev 0.01 --directions 24 --ladder 0.7 0.85 1.0 1.1 1.2 1.3 --w-worst 4 --max-drop 1.5 --guard-levels 2 --backtracks 3 \
  --gradient smoothed --samples 4 --sigma 0.2 \
  --init-params docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/params.json --tune-replan 0.8015865683555603 --tune-step-vel-mix 0.5880601406097412 --tune-foot-shift 0.01525 \
  --boundary docs/tune_mjx_walk/toro_guard4_gpu/boundary/b_main_results.json \
  --aux-setting 0.6 0.15 0.15 --aux-boundary docs/tune_mjx_walk/toro_guard4_gpu/boundary/b_aux06_results.json --aux-setting 0.8 0.25 0.3 --aux-boundary docs/tune_mjx_walk/toro_guard4_gpu/boundary/b_aux08_results.json \
  --validate-refine full --no-progress --out docs/tune_mjx_walk/toro_foot_shift_cpu
