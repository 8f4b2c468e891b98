#!/usr/bin/env bash
# PREPARED with call.sh, NOT RUN (no GPU run to finish).
# Run from the repository root after call.sh: its logged steps (checkpoint.json, unpacked here from the call's
# tuneJ.tgz) finished on this project's CPU (--finish: none evaluated again; the guard's step chosen) and read by the
# strict validation sweeps, the untuned walk read in the same run: the Fig. 5 setting and the held-out one, each at
# one push time and as push-phase maps at three push times 6 ms apart (--validate-ensemble 3 0.006). The command is
# ../toro_foot_shift_jitter_cpu/run.sh's (the same options as call.sh's tuning), with this folder and --finish.
R=docs/tune_mjx_walk/toro_foot_shift_gpu EXTRA="--finish" LOG=finish.log exec bash docs/tune_mjx_walk/toro_foot_shift_jitter_cpu/run.sh
