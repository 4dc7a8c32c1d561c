#!/bin/bash
# Off-grid check of issue 16: the four controllers with pushes at other instants of the step
# and with a longer push (0.2 s at 3 s), 6 directions x 7 forces. The paper's grid pushes at
# 3 s, the right foot's lift-off; 2.5 s and 3.5 s are 0.5 s into a swing (left, right), when
# its footprint freezes 0.2 s before touch-down; 2.85 s is the double support before the
# grid's lift-off, 3.3 s the middle of the right swing (docs/deviations.md §15).
# The 0.2-s push is tested at half the forces (15-75 N), so that its impulses are those of
# the 0.1-s pushes (3-15 N s) and the grid resolves the 3-6 N s where every controller fails.
#   OUT=DIR CONTROLLERS="jis jis-adapt jis-policy ismpc" WORKERS=2 [POLICY=PREFIX] \
#     bash evaluation/push_offgrid.sh
# (POLICY: the jis-policy to run, by default the shipped one)
# SPECS ("TIME DURATION FORCE..." per case, separated by ';') and DIRECTIONS replace the
# cases and directions above (evaluation/push_offgrid_full.sh sets them).
SPECS=${SPECS:-"2.5 0.1 30 50 70 90 110 130 150; 3.5 0.1 30 50 70 90 110 130 150;
2.85 0.1 30 50 70 90 110 130 150; 3.3 0.1 30 50 70 90 110 130 150; 3.0 0.2 15 25 35 45 55 65 75"}
IFS=';' read -r -a cases <<< "${SPECS//$'\n'/ }"
for spec in "${cases[@]}"; do
  set -- $spec
  time=$1 duration=$2
  shift 2
  jis-eval push-campaign --controller ${CONTROLLERS:-jis jis-adapt jis-policy ismpc} --no-progress \
    ${POLICY:+--policy "$POLICY"} \
    --workers "${WORKERS:-2}" --push-time "$time" --push-duration "$duration" \
    --directions ${DIRECTIONS:-0 60 120 180 240 300} --forces "$@" \
    --out "${OUT:-push-offgrid}/t$time-d$duration"
done
