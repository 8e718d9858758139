# The graph on WECC-179 (the paper's wNAPS rebuilt): plant on the batch engine (the engine the
# shipped WECC model's data set comes from, so online y0 matches training), supervisor,
# coordinator, one agent per DC (7). The paper's fault at bus 157.
case: wecc179
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: config/nodes/grid_sim.yaml
    overrides: {case: wecc179, engine: batch, fault_bus: 157, wait_for_graph_s: 90.0}
  - package: tac_supervisor
    executable: supervisor
    params: config/nodes/supervisor.yaml
    overrides: {case: wecc179}
  - package: tac_coordinator
    executable: coordinator
    params: config/nodes/coordinator.yaml
    overrides: {case: wecc179}
  - package: tac_ibr_agents
    executable: ibr_agent
    params: config/nodes/ibr_agent.yaml
    for_each_dc: true
