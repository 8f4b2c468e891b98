#!/bin/bash
# The run's result as strict push-phase maps at three push times 6 ms apart in both settings (this project's 2-core CPU,
# float32); the untuned walk's maps of the same day are ../../toro_svm_gpu/diagnostic_foot_shift/ensemble/untuned/.
R=docs/tune_mjx_walk/toro_foot_shift_cpu
C="--backend mjx --robot toro --directions 24 --strategies ankle+step --refine full --no-progress --params $R/result.json"
python -m experiments.push_phase_map $C --push-times 0.044,0.05,0.056 --out $R/ensemble/fig5 > $R/ensemble/fig5.log 2>&1
python -m experiments.push_phase_map $C --t-ss 0.7 --t-ds 0.2 --push-time 0.25 --push-times 0.244,0.25,0.256 --out $R/ensemble/heldout > $R/ensemble/heldout.log 2>&1
