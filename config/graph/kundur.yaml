# The default graph on the Kundur two-area case: plant, supervisor, coordinator, one agent per DC.
case: kundur
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: config/nodes/grid_sim.yaml
    overrides: {case: kundur, fault_bus: 8, wait_for_graph_s: 60.0}
  - package: tac_supervisor
    executable: supervisor
    params: config/nodes/supervisor.yaml
    overrides: {case: kundur}
  - package: tac_coordinator
    executable: coordinator
    params: config/nodes/coordinator.yaml
    overrides: {case: kundur}
  - package: tac_ibr_agents
    executable: ibr_agent
    params: config/nodes/ibr_agent.yaml
    for_each_dc: true
