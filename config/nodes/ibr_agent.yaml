# Parameters of tac_ibr_agents/ibr_agent (schema: tac_ros.params.IbrAgentParams)
/**:
  ros__parameters:
    use_sim_time: true
    dc_id: dc1
    in_service: true
    command_latency: "0.0"
    heartbeat_period_s: 0.1
    seed: 0
    lockstep: false
