# The graph on WECC-179 (the paper's wNAPS rebuilt; the default): plant on the batch engine (the
# engine the shipped WECC model's data set comes from, so online y0 matches training), supervisor,
# coordinator, one agent per DC (7, each in ibr/<dc>). Every node takes its parameters from the
# case's one file; the case is set here, once. The paper's fault at bus 157.
case: wecc179
# every node signs what it sends and checks what it takes (tac.runtime.auth): `auto` makes a key
# ring (a pair per node) per run; `tac keys init --graph THIS_FILE` makes a lasting one to name here
keys: auto
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: config/nodes/wecc179.yaml
    overrides: {fault_bus: 157, horizon_s: 20.0, wait_for_graph_s: 90.0}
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
  # optional: the live view in Foxglove (tac view; `tac demo --view` adds it), on ws://127.0.0.1:8765
  # - package: tac_view
  #   executable: view
  #   params: config/nodes/wecc179.yaml
