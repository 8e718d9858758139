# Parameters of tac_coordinator/coordinator (schema: tac_ros.params.CoordinatorParams)
/**:
  ros__parameters:
    use_sim_time: true
    case: kundur
    model: ""
    steady_state_window_s: 1.0
    heartbeat_timeout_s: 1.0
    search: auto
    compute_latency: "0.0"
    lockstep: false
