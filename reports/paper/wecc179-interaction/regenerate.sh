#!/usr/bin/env bash
# Regenerates, in one command, section i (interaction strength) of the paper report for the
# independently tuned DC designs of WECC-179 (issue 31): the designs, a REDUCED data set and a DIC
# model with CV per design, then sections a, e and i of one report per design, the k = 1 report
# (this folder) putting the others beside it. Run from the repository root after `source env.sh`.
#
# Reduced sizes (the paper's full set is 13 OCs x 11 faults x 128 = 18,304 simulations per
# design; four of them did not fit the time on 2 shared cores):
#   data: OC2 (the base OC, the paper's faults 157 / 69) and OC6, every fault (11), every
#         combination (128): 22 events x 128 = 2,816 simulations per design, batch engine
#   model: one structured model (the shipped one's shape), 2 configs (150 / 300 epochs) x 3-fold
#          CV grouped by fault, the chosen one retrained on every event (split none, 1 seed)
#   section e: the 11 faults at the base OC2 (not OC6), tau 0.149/0.5/1/2 s
#   MBC: not computed (--no-mbc)
# Measured wall times (2 cores shared with other jobs, load average 9-19, everything niced):
#   design: 201 s; data: 873-893 s (k1, k3, two at a time while a third OC was still planned),
#   658-664 s (k1.5, k2, two at a time); training: 308-332 s (k1, k3), 100-102 s (k1.5, k2);
#   sections a,i: about 25 s per design; section i alone: 5-50 s.
#   residue: data 500 s, training 78 s. Section e on the 11 faults of OC2 (rerun as e,i, two at a
#   time): 452-483 s (k1, k3), 290-294 s (k1.5, k2), 155 s (residue); each section's own wall
#   time is on its "Regenerate" line.
set -euo pipefail
R=reports/paper/wecc179-interaction
tac design dcs --case wecc179 --k 1,1.5,2,3
for k in 1 1.5 2 3; do
  d=independent-k$k
  tac data generate --case wecc179@$d --out data/$d --engine batch --ocs OC2,OC6
  tac train --data data/$d --out runs/$d --split none --arch structured --width 64 \
    --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 150 300 \
    --batch-size 4 --folds 3 --group-by fault --threads 1 --quiet
  out=$R/k$k
  [ "$k" = 1 ] && out=$R
  tac experiment paper --case wecc179@$d --data data/$d --model runs/$d --out $out \
    --sections a,e,i --no-mbc --delay-model none --quiet
done
# the default `residue` design on the same reduced set, for reference (its held-out row is the
# shipped model models/wecc179/eval/ocs-OC6-OC10/structured-ens5 on this set's OC6 events)
tac data generate --case wecc179@residue --out data/residue --engine batch --ocs OC2,OC6
tac train --data data/residue --out runs/residue --split none --arch structured --width 64 \
  --enc-hidden 128x2 --combo-hidden 64 --head-hidden none --lr 3e-3 --epochs 150 300 \
  --batch-size 4 --folds 3 --group-by fault --threads 1 --quiet
tac experiment paper --case wecc179@residue --data data/residue --model runs/residue \
  --out $R/residue --sections a,e,i --no-mbc --delay-model none --quiet
tac experiment paper --case wecc179@independent-k1 --data data/independent-k1 \
  --model runs/independent-k1 --out $R --sections i --no-mbc \
  --delay-model none --compare $R/k1.5,$R/k2,$R/k3,$R/residue --quiet
