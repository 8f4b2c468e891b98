#!/usr/bin/env bash
# issue 11 GPU call, PREPARED, NOT RUN (2026-12-24: 15 calls 08:25-09:57 UTC started no GPU): toro_svm_gpu's run exactly (its call.sh: the same start, objective, guard, backtracking,
# smoothed gradient, validations) with the virtual foot's forward shift as one more leaf, started centred
# (--tune-foot-shift 0): does the tuner find the short heel by itself? toro_svm_gpu (centred foot) grew the foot to
# 16.1 cm: Fig. 5 +15.7 %, held out -3.1 %; the hand-set heel 5 / toe 8.05 cm meets both (../toro_svm_gpu/diagnostic_foot_shift).
EXTRA="--tune-foot-shift 0 ${EXTRA:-}" exec bash docs/tune_mjx_walk/toro_svm_gpu/call.sh
