# The fault campaign of issue 13 (`tac experiment faults`): ten fault buses of WECC-179 at two
# operating conditions (20 events), each unimpaired and under every scenario of
# tac_tools.experiment_faults.SCENARIOS, in closed loop and lockstep, Total Action to 12 s (the
# model estimates it to 20 s; 12 s holds most of it and keeps the 160 runs under an hour). Report:
# reports/faults/wecc179/README.md
case: wecc179
graph: config/graph/wecc179.yaml
ocs: [OC2, OC9]
faults: [57, 157, 69, 107, 154, 85, 13, 7, 160, 112]
horizon_s: 12.0
seed: 0
lockstep_timeout_s: 3.0
