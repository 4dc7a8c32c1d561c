#!/bin/bash
# Issue 16's off-grid check as the issue asks it: the paper's campaign itself (12 directions
# every 30 deg, 16 forces, the four controllers) with the push at two other instants of the
# step, 2.85 s (the double support before the grid's lift-off) and 3.3 s (the middle of the
# right swing), and with another duration, 0.2 s at 3 s. The 0.2-s push is tested at half
# the forces, 15-90 N every 5 N, so that its impulses are the grid's (3-18 N s).
# evaluation/push_offgrid.sh is the cheaper screen (6 directions, 20-N steps).
#   OUT=DIR CONTROLLERS="jis jis-adapt jis-policy ismpc" WORKERS=2 [POLICY=PREFIX] \
#     bash evaluation/push_offgrid_full.sh
# (POLICY: the jis-policy to run, by default the shipped one). Resumable, as every campaign.
set -eu
SPECS="2.85 0.1 $(seq -s ' ' 30 10 180); 3.3 0.1 $(seq -s ' ' 30 10 180); 3.0 0.2 $(seq -s ' ' 15 5 90)" \
DIRECTIONS="$(seq -s ' ' 0 30 330)" OUT="${OUT:-push-offgrid-full}" \
  exec bash "$(dirname "$0")/push_offgrid.sh"
