# Parameters of tac_supervisor/supervisor (schema: tac_ros.params.SupervisorParams)
/**:
  ros__parameters:
    use_sim_time: true
    channels_from_case: kundur
    lag_time_s: 0.1
    repair_method: minimal_error
    history_frames: 600
    diagnostics_period_s: 1.0
