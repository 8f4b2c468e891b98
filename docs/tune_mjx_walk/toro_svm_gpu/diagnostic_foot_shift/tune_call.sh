#!/usr/bin/env bash
# issue 11 GPU call, PREPARED, NOT RUN (2026-12-24: no device time was left): toro_svm_gpu's tuning (../call.sh) started
# from this folder's hand-set parameters (heel 5 cm, toe 8.05 cm) with the virtual foot's shift as one more leaf
# (--tune-foot-shift 0.01525): does the tuner keep, or improve on, a point that meets both halves of the aim?
# The options in EXTRA come after ../call.sh's own, so they replace its start (argparse keeps the last value of each).
D=docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift
EXTRA="--init-params $D/params.json --tune-replan 0.8015865683555603 --tune-step-vel-mix 0.5880601406097412 --tune-foot-shift 0.01525 ${EXTRA:-}" \
  exec bash docs/tune_mjx_walk/toro_svm_gpu/call.sh
