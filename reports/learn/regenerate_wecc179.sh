#!/usr/bin/env bash
# Regenerates the shipped WECC-179 TA model (models/wecc179/) and its reports (reports/learn/wecc179/)
# from the dataset data/wecc179 (tac data generate --engine batch: 13 OCs x 11 faults x 128
# combinations, 20 s = the paper's 18,304 simulations). One CPU thread. Run from the repository root.
set -euo pipefail
D=data/wecc179
M=models/wecc179
R=reports/learn/wecc179
ST="--arch structured --width 64 --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 600 --batch-size 4 --threads 2 --quiet"

# 0. the dataset (about 20-40 minutes here with two processes; resumable)
# tac data generate --case wecc179 --out $D --engine batch
# 1. model selection: 3-fold CV grouped by OC on the training OCs (OC6, OC10 held out); the
#    config with the best CV Spearman (w64, enc 128x2, 600 epochs: 0.9825) is the one used below
tac train --data $D --out runs/wecc179-cv --split "ocs:OC6,OC10" --arch structured --width 32 64 \
  --enc-hidden 64x2 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 600 --batch-size 4 \
  --folds 3 --group-by oc --threads 1 --quiet
# 2. that config as a 5-seed ensemble on the held-out-OC split, then on every event (shipped)
tac train --data $D --out $M/eval/ocs-OC6-OC10/structured-w64-ens5 --split "ocs:OC6,OC10" $ST --folds 1 --ensemble 5
tac train --data $D --out $M/default --split none $ST --folds 1 --ensemble 5
# 3. reports
tac evaluate --model $M/eval/ocs-OC6-OC10/structured-w64-ens5 --data $D --out $R/ocs-OC6-OC10-structured-w64-ens5 --quiet --threads 1
tac bench decide --model $M/default --json $R/bench_decide.json | tee $R/bench_decide.txt
