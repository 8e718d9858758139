#!/usr/bin/env bash
# Regenerates the shipped WECC-179 TA model (models/wecc179/) and its reports (reports/learn/wecc179/)
# from the dataset data/wecc179 (tac data generate --engine batch: 13 OCs x 11 faults x 128
# combinations, 20 s = the paper's 18,304 simulations). One CPU thread. Run from the repository root.
set -euo pipefail
D=data/wecc179
M=models/wecc179
R=reports/learn/wecc179
ST="--arch structured --width 32 --enc-hidden 64x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 300 --batch-size 4 --threads 1 --quiet"

# 0. the dataset (about 20-40 minutes here with two processes; resumable)
# tac data generate --case wecc179 --out $D --engine batch
# 1. held-out OCs (the paper's OC6 and OC10) and a held-out fault
tac train --data $D --out $M/eval/ocs-OC6-OC10/structured --split "ocs:OC6,OC10" $ST --folds 1
tac train --data $D --out $M/eval/fault-154/structured --split "faults:154" $ST --folds 1
# 2. the shipped model (what the coordinator loads): every event
tac train --data $D --out $M/default --split none $ST --folds 1
# 3. reports
tac evaluate --model $M/eval/ocs-OC6-OC10/structured --data $D --out $R/ocs-OC6-OC10-structured --quiet --threads 1 --learning-curve
tac evaluate --model $M/eval/fault-154/structured --data $D --out $R/fault-154-structured --quiet --threads 1
tac bench decide --model $M/default --json $R/bench_decide.json | tee $R/bench_decide.txt
