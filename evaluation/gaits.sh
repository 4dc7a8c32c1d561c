#!/usr/bin/env bash
# The paper's gait experiments (Section VII-A/B) and the ablations; outputs in ${OUT:-results/gaits}.
# In the paper setup; extra arguments are passed on, e.g. --setup servo or --mpc.* / --world.*.
set -u
OUT=${OUT:-results/gaits}
mkdir -p "$OUT"
for gait in standard long-step short-step; do
  jis-eval gait "$gait" --json "$OUT/$gait.json" --plot "$OUT/$gait.png" "$@"
  jis-eval gait "$gait" --track zmp --json "$OUT/$gait-zmp.json" --plot "$OUT/$gait-zmp.png" "$@"
  jis-eval gait "$gait" --no-joint-limits --json "$OUT/$gait-nojl.json" "$@"
done
