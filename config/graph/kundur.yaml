# The graph on the Kundur two-area case: plant, supervisor, coordinator, one agent per DC (each in
# ibr/<dc>). Every node takes its parameters from the case's one file; the case is set here, once.
case: kundur
# every node signs what it sends and checks what it takes (tac.runtime.auth): `auto` makes a key
# ring (a pair per node) per run; `tac keys init --graph THIS_FILE` makes a lasting one to name here
keys: auto
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: config/nodes/kundur.yaml
    overrides: {fault_bus: 8, horizon_s: 20.0, wait_for_graph_s: 60.0}
  - package: tac_supervisor
    executable: supervisor
    params: config/nodes/kundur.yaml
  - package: tac_coordinator
    executable: coordinator
    params: config/nodes/kundur.yaml
  - package: tac_ibr_agents
    executable: ibr_agent
    params: config/nodes/kundur.yaml
    for_each_dc: true
  # optional: the live view in Foxglove (tac view; `tac demo --view` adds it), on ws://127.0.0.1:8765
  # - package: tac_view
  #   executable: view
  #   params: config/nodes/kundur.yaml
