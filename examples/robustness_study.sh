#!/bin/sh
# The example robustness study of docs/scaling_out.md: the DAFC and the FAT on the same 2000
# single-link plants, each with a command-entry step of 0-100 V at 15 s and a motor resistance
# within +-20 % of the rig's, computed on a local Dask cluster of two workers, then its pictures.
#
#     examples/robustness_study.sh [OUT]          # default results/robustness_study
#
# fjedr-sweep and fjedr-report are the installed commands (make venv; . .venv/bin/activate).
set -e
OUT=${1:-results/robustness_study}
fjedr-sweep --runs 2000 --controller dafc,fat --disturbance 60 --seed 1 \
    --vary plant_simulator.disturbance.amplitude=0:100 \
    --vary plant_simulator.motor.resistance=1.6:2.4 \
    --chunk-runs 250 --workers 2 --out "$OUT"
fjedr-report --sweep "$OUT"
