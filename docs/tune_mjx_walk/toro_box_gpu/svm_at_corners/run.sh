#!/usr/bin/env bash
# toro_svm_gpu's tuned parameters read strictly on this project's 2-core CPU (float32) in the two new box corners
# (run from the repository root; 282 s and 285 s on 2026-12-23); compare with ../boundary/ (the untuned walk, same reading).
D=docs/tune_mjx_walk/toro_box_gpu/svm_at_corners
P=docs/tune_mjx_walk/toro_svm_gpu/result.json
for b in "c0625|--t-ss 0.6 --t-ds 0.25 --push-time 0.25" "c0815|--t-ss 0.8 --t-ds 0.15 --push-time 0.2"; do
  name=${b%%|*}
  python -m experiments.fig5_polar_sweep --backend mjx --robot toro --directions 24 --strategies ankle+step --refine full \
    --no-progress ${b#*|} --params $P --out $D/$name > $D/$name.log 2>&1
done
