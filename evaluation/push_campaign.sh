#!/usr/bin/env bash
# The paper's push-recovery campaign (Section VII-C, Fig. 4) with its defaults: 0.2 m/s,
# 1-s steps, 0.1-s pushes at t = 3 s, 12 directions every 30 deg, 30..180 N every 10 N.
# Resumable: rerun the same command after an interruption. Extra arguments are passed on,
# e.g. --controller jis ismpc, --workers 4, --setup servo (the position-controlled variant;
# default: the paper setup) or field changes such as --friction 0.8 or --mpc.* / --world.*.
set -eu
exec jis-eval push-campaign --out "${OUT:-results/push-campaign}" "$@"
