# Parameters of tac_ibr_agents/ibr_agent (schema: tac_ros.params.IbrAgentParams)
/**:
  ros__parameters:
    dc_id: dc1
    in_service: true
    command_latency: "fixed:0"
    command_loss_probability: 0.0
    heartbeat_period_s: 0.1
    seed: 0
