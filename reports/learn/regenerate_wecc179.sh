#!/usr/bin/env bash
# Regenerates, in one command, the WECC-179 data set data/wecc179 (tac data generate --engine batch:
# 13 OCs x 11 faults x 128 combinations, 20 s = the paper's 18,304 simulations; resumable: a
# complete data set is kept), the shipped TA model (models/wecc179/), its reports
# (reports/learn/wecc179/) and the feature check (reports/features/wecc179/). Run from the
# repository root after `source env.sh`; about 45 minutes on a 2-core machine.
set -euo pipefail
D=data/wecc179
M=models/wecc179
R=reports/learn/wecc179
ST="--arch structured --width 64 --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 600 --batch-size 4 --augment pmu --quiet"

# 0. the dataset (about 20 minutes here on both cores; resumable)
tac data generate --case wecc179 --out $D --engine batch
# 1. model selection: 3-fold CV grouped by OC on the training OCs (OC6, OC10 held out), with and
#    without training on the PMU model's y0 (tac.learn.augment); the chosen config is the one below
tac train --data $D --out runs/wecc179-cv --split "ocs:OC6,OC10" --arch structured --width 64 \
  --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 600 --batch-size 4 \
  --augment none pmu --folds 3 --group-by oc --val-pmu --threads 1 --quiet | tee $R/cv.txt
# 2. that config as a 5-seed ensemble on the held-out-OC split, then on every event (shipped)
rm -rf $M/eval/ocs-OC6-OC10/structured-ens5.new $M/default.new
tac train --data $D --out $M/eval/ocs-OC6-OC10/structured-ens5.new --split "ocs:OC6,OC10" $ST --threads 1 --folds 1 --ensemble 5
tac train --data $D --out $M/default.new --split none $ST --threads 2 --folds 1 --ensemble 5
for m in $M/eval/ocs-OC6-OC10/structured-ens5 $M/default; do rm -rf $m && mv $m.new $m; done
# 3. reports
tac evaluate --model $M/eval/ocs-OC6-OC10/structured-ens5 --data $D --out $R/ocs-OC6-OC10-structured-ens5 --quiet --threads 1
tac bench decide --model $M/default --json $R/bench_decide.json | tee $R/bench_decide.txt
# 4. the features across the measurement chain (ANDES and the PMU model), on held-out sampled OCs
tac validate features --case wecc179 --ocs random:4:9137
