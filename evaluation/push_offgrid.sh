#!/bin/bash
# Off-grid check of issue 16: two other push instants and another duration, jis-adapt vs jis-policy.
for spec in "2.5 0.1" "3.5 0.1" "3.0 0.2"; do
  set -- $spec
  jis-eval push-campaign --controller jis-adapt jis-policy --no-progress \
    --push-time $1 --push-duration $2 --directions 0 60 120 180 240 300 --forces 30 50 70 90 110 130 150 \
    --out "${OUT:-push-offgrid}/t$1-d$2"
done
