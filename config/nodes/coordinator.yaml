# Parameters of tac_coordinator/coordinator (schema: tac_ros.params.CoordinatorParams)
/**:
  ros__parameters:
    model: ""
    dc_ids: [dc1]
    steady_state_window_s: 1.0
    heartbeat_timeout_s: 1.0
    search: exhaustive
    compute_latency: "fixed:0"
