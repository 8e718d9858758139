#!/usr/bin/env bash
# Regenerates the shipped Kundur TA models (models/kundur/) and their reports (reports/learn/kundur/)
# from the dataset data/kundur (tac data generate --engine batch, 13 OCs x faults 6,7,8,9 x 8
# combinations), made here first.
# One CPU thread; about 15 minutes on a shared 2-core machine. Run from the repository root.
set -euo pipefail
D=data/kundur
M=models/kundur
R=reports/learn/kundur
ST="--arch structured --width 32 --enc-hidden 64x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 400 --batch-size 4 --threads 1 --quiet"
ML="--arch mlp --hidden 256x3 --lr 3e-3 --epochs 400 --batch-size 4 --threads 1 --quiet"

# 0. the dataset (the batch engine; resumable: a complete data set is kept)
tac data generate --case kundur --out $D --faults 6,7,8,9 --engine batch
# 1. model selection: 3-fold CV grouped by OC over the grid, test on held-out OCs OC6 and OC10
tac train --data $D --out $M/eval/ocs-OC6-OC10/structured --split "ocs:OC6,OC10" --arch structured \
  --width 32 64 --enc-hidden 64x2 --head-hidden none 32 --lr 3e-3 1e-2 --epochs 200 400 --batch-size 4 \
  --folds 3 --group-by oc --threads 1 --quiet
tac train --data $D --out $M/eval/ocs-OC6-OC10/mlp --split "ocs:OC6,OC10" --arch mlp \
  --hidden 64x3 256x3 --lr 3e-3 1e-2 --epochs 200 400 --batch-size 4 --folds 3 --group-by oc --threads 1 --quiet
# 2. the configs chosen in 1 (printed as "chosen: ..."), on other event-wise splits (no CV)
tac train --data $D --out $M/eval/fault-9/structured --split "faults:9" $ST --folds 1
tac train --data $D --out $M/eval/fault-9/mlp --split "faults:9" $ML --folds 1
tac train --data $D --out $M/eval/ocs-OC6-OC10-OC13/structured --split "ocs:OC6,OC10,OC13" $ST --folds 1
tac train --data $D --out $M/eval/ocs-OC6-OC10-OC13/mlp --split "ocs:OC6,OC10,OC13" $ML --folds 1
# 3. the shipped models: chosen configs trained on every event (default = what the coordinator loads)
tac train --data $D --out $M/default --split none $ST --folds 1
tac train --data $D --out $M/mlp --split none $ML --folds 1
# 4. reports (fixed set = all DCs on), learning curve on the OC split
for s in ocs-OC6-OC10 fault-9 ocs-OC6-OC10-OC13; do
  for a in structured mlp; do
    extra=""
    if [ $s = ocs-OC6-OC10 ]; then extra="--learning-curve"; fi
    tac evaluate --model $M/eval/$s/$a --data $D --out $R/$s-$a --quiet --threads 1 $extra
  done
done
# 5. decision latency of the shipped model (one CPU thread)
tac bench decide --model $M/default --json $R/bench_decide.json | tee $R/bench_decide.txt
