# Parameters of tac_supervisor/supervisor (schema: tac_ros.params.SupervisorParams)
/**:
  ros__parameters:
    use_sim_time: true
    case: kundur
    pmu_config: ""
    lag_time_s: 0.1
    repair_method: minimal-error
    poll_period_s: 0.005
    diagnostics_period_s: 1.0
    lockstep: false
