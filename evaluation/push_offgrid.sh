#!/bin/bash
# Off-grid check of issue 16: the four controllers with pushes at two other instants of the
# gait cycle (2.5 s, 3.5 s) and with a longer push (0.2 s at 3 s), 6 directions x 7 forces.
#   OUT=DIR CONTROLLERS="jis jis-adapt jis-policy ismpc" WORKERS=2 bash evaluation/push_offgrid.sh
for spec in "2.5 0.1" "3.5 0.1" "3.0 0.2"; do
  set -- $spec
  jis-eval push-campaign --controller ${CONTROLLERS:-jis jis-adapt jis-policy ismpc} --no-progress \
    --workers "${WORKERS:-2}" --push-time $1 --push-duration $2 \
    --directions 0 60 120 180 240 300 --forces 30 50 70 90 110 130 150 \
    --out "${OUT:-push-offgrid}/t$1-d$2"
done
