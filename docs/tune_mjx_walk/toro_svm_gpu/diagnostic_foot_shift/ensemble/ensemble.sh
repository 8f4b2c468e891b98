#!/bin/bash
# The strict push-phase maps of this folder (2026-12-24, this project's 2-core CPU, float32): the shifted foot and the
# untuned walk at three push times 6 ms apart, in the Fig. 5 setting and in the held-out gait. Run from the repository root.
D=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift
C="--backend mjx --robot toro --directions 24 --strategies ankle+step --refine full --no-progress"
for n in shifted untuned; do
  P=""; [ $n = shifted ] && P="--params $D/params.json"
  python -m experiments.push_phase_map $C $P --push-times 0.044,0.05,0.056 --out $D/ensemble/$n/fig5
  python -m experiments.push_phase_map $C $P --t-ss 0.7 --t-ds 0.2 --push-time 0.25 --push-times 0.244,0.25,0.256 --out $D/ensemble/$n/heldout
done
