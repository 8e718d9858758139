# Parameters of tac_grid_sim/grid_sim (schema: tac_ros.params.GridSimParams)
/**:
  ros__parameters:
    case: kundur
    operating_condition: ""
    engine: andes
    step_s: 0.0
    real_time_factor: 1.0
    horizon_s: 20.0
    pmu_config: ""
    fault_bus: 0
    fault_time_s: 2.0
    fault_duration_s: 0.05
    result_path: ""
    wait_for_graph_s: 0.0
    lockstep: false
    lockstep_timeout_s: 30.0
