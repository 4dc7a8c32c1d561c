#!/usr/bin/env bash
# The whole evaluation in one folder: the push campaign (Section VII-C, Fig. 4), the gait
# table with JIS-MPC's ablations (Section VII-A/B), the compute benchmark and the videos,
# compared with the paper's claims in ${OUT:-results/report}/report.md.
# Resumable: rerun the same command after an interruption (finished runs are reused).
# Extra arguments are passed on, e.g. --quick (push grid every 90 deg, 30..180 N every 30 N),
# --workers 4, --controller jis ismpc, --no-videos, --setup servo (the position-controlled
# variant; the default is the paper's loop: acceleration-actuated joints, MPC from the
# measured state; see jis_gym/setups.py).
set -eu
exec jis-eval report --out "${OUT:-results/report}" "$@"
