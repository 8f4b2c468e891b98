#!/usr/bin/env bash
# The shifted foot read strictly on this project's 2-core CPU (float32) in the two gaits of toro_box_gpu's box corners,
# which neither toro_svm_gpu's objective nor the choice of the shifted foot saw (run from the repository root);
# compare with docs/tune_mjx_walk/toro_box_gpu/boundary/ (the untuned walk, same reading).
D=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/corners
P=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/params.json
for b in "c0625|--t-ss 0.6 --t-ds 0.25 --push-time 0.25" "c0815|--t-ss 0.8 --t-ds 0.15 --push-time 0.2"; do
  name=${b%%|*}
  python -m experiments.fig5_polar_sweep --backend mjx --robot toro --directions 24 --strategies ankle+step --refine full \
    --no-progress ${b#*|} --params $P --out $D/$name > $D/$name.log 2>&1
done
