# The WECC-179 graph (config/graph/wecc179.yaml) with the plant on ANDES, the reference engine,
# instead of the batch engine the shipped model's data set comes from: the same y0 definition
# (tac.grid.features) either way, so the decision should not change. ANDES does not keep up with
# real time on WECC-179: run it with `tac demo --graph config/graph/wecc179_andes.yaml
# --real-time-factor 0`.
case: wecc179
# every node signs what it sends and checks what it takes (tac.runtime.auth): `auto` makes a key
# ring (a pair per node) per run; `tac keys init --graph THIS_FILE` makes a lasting one to name here
keys: auto
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: config/nodes/wecc179.yaml
    overrides: {fault_bus: 157, horizon_s: 20.0, wait_for_graph_s: 90.0, engine: andes}
  - package: tac_supervisor
    executable: supervisor
    params: config/nodes/wecc179.yaml
  - package: tac_coordinator
    executable: coordinator
    params: config/nodes/wecc179.yaml
  - package: tac_ibr_agents
    executable: ibr_agent
    params: config/nodes/wecc179.yaml
    for_each_dc: true
