#!/usr/bin/env bash
# issue 11 GPU call, PREPARED, NOT RUN (2026-12-24: 15 calls 08:25-09:57 UTC started no GPU): toro_svm_gpu's tuning (its call.sh: three walks, ladder, guard, backtracking, smoothed
# gradient) started from the hand-set shifted foot (toro_svm_gpu/diagnostic_foot_shift: heel 5 cm, toe 8.05 cm) with the
# shift as a leaf, and each boundary push run at three push times 6 ms apart (--push-jitter 3 0.006: 0.044 / 0.05 /
# 0.056 s in the Fig. 5 walk), the times the strict readings use: the CPU run toro_foot_shift_cpu, tuned at one push
# time, lost 285 degrees at 0.056 s. Tuning only (no validation sweeps): the strict readings run on the CPU afterwards
# (run.sh here). A run killed by the time limit leaves checkpoint.json in tuneJ.tgz for `--finish`.
EXTRA="--push-jitter 3 0.006 --validate-directions 0 --no-heldout ${EXTRA:-}" \
  exec bash docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/tune_call.sh
