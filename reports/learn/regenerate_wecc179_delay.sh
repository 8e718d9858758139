#!/usr/bin/env bash
# Regenerates the delay-aware WECC-179 surrogate (issue 16 item 4): data sets with the
# combination switched at t_clear + tau for tau = 0.2, 1, 1.5 and 2 s (the paper's data set,
# data/wecc179, is tau = 0.5 s: t_switch 2.55 s; 0.2 s is about the earliest, the features' span
# ends 0.167 s after clearing), each 13 OCs x 11 faults x 128 combinations on the batch engine;
# then the held-out-OC model and the shipped model with the delay as an input, and their
# reports beside the delay-blind model's. Run from the repository root after `source env.sh`,
# after regenerate_wecc179.sh (it needs data/wecc179); about 90 minutes on a 2-core machine.
set -euo pipefail
D=data/wecc179
DD=data/wecc179-delay
TAUS="0.2 1 1.5 2"
M=models/wecc179
R=reports/learn/wecc179
ST="--arch structured --width 64 --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 200 --batch-size 4 --augment pmu --quiet --folds 1 --ensemble 5"

# 0. the data sets (about 9 minutes each here; resumable)
for tau in $TAUS; do
  tac data generate --case wecc179 --out $DD/tau$tau --engine batch \
    --t-switch "$(python -c "print(round(2.05 + $tau, 6))")"
done
SETS="$D $(for tau in $TAUS; do printf '%s ' $DD/tau$tau; done)"
# 1. the delay-aware model on the held-out-OC split (OC6, OC10 held out), then on every event
rm -rf $M/eval/ocs-OC6-OC10/delay-aware-ens5.new $M/delay-aware.new
tac train --data $SETS --out $M/eval/ocs-OC6-OC10/delay-aware-ens5.new --split "ocs:OC6,OC10" $ST --threads 1
tac train --data $SETS --out $M/delay-aware.new --split none $ST --threads 1
for m in $M/eval/ocs-OC6-OC10/delay-aware-ens5 $M/delay-aware; do rm -rf $m && mv $m.new $m; done
# 2. held-out OCs scored per switching delay: the delay-aware model and the delay-blind one
tac evaluate --model $M/eval/ocs-OC6-OC10/delay-aware-ens5 --data $SETS --out $R/delay/ocs-OC6-OC10-delay-aware --fixed-set dc63,dc79,dc107,dc140 --quiet --threads 1
tac evaluate --model $M/eval/ocs-OC6-OC10/structured-ens5 --data $SETS --split "ocs:OC6,OC10" --out $R/delay/ocs-OC6-OC10-delay-blind --fixed-set dc63,dc79,dc107,dc140 --quiet --threads 1
# 3. the paper's section e with it (delay-aware DIC beside delay-blind DIC, the oracle per delay
#    and the fixed set on before the fault; g and h read e), and the closed-loop sweep on the graph
tac experiment paper --case wecc179 --data $D --model $M/default --out reports/paper/wecc179 \
  --sections e,g,h --lc-counts 4,8,13,26,52 --lc-test-ocs 8 --lc-data data/wecc179-sampled \
  --compare reports/paper/wecc179-frequency-gain
tac experiment delay --config config/experiments/delay_wecc179_aware.yaml --out reports/delay/wecc179-aware
