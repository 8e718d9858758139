# Parameters of every node of the Kundur two-area graph, in one ROS
# params file (schema: tac_ros.params). Each node's section comes first (/**/<node>: that node
# in any namespace), the case last, once for every node, under /**: rcl applies sections in the
# order they first appear, and a command-line -p is a /** entry, so `-p horizon_s:=60` wins over
# the sections above. Start each node with
# Keys (every node but the view: signing_key, trusted_keys, insecure) are not here: they come from
# the graph file's keys (tac launch), or by hand -p signing_key:=<ring>/<name>.key
# -p trusted_keys:=<ring> (README, "Run it node by node").
#   tac run <package> <executable> --ros-args --params-file config/nodes/kundur.yaml [...]
/**/grid_sim:
  ros__parameters:
    use_sim_time: false        # the plant publishes /clock
    operating_condition: ""
    engine: andes
    step_s: 0.0
    real_time_factor: 1.0
    horizon_s: 120.0
    pmu_config: ""
    fault_bus: 0               # none scheduled: inject one with `tac fault inject --bus N`
    fault_time_s: 2.0
    fault_duration_s: 0.05
    result_path: ""
    wait_for_graph_s: 120.0    # wait for every agent and subscriber before stepping
    lockstep: false
    lockstep_timeout_s: 30.0
    auth_window_s: 5.0         # a signed input stamped further than this (sim s) from the node's clock is refused
/**/supervisor:
  ros__parameters:
    use_sim_time: true
    pmu_config: ""
    pmu_intake: batch       # grid/pmu_batch, one message per plant step; per_pmu: grid/pmu/<id>
    lag_time_s: 0.1
    repair_method: minimal-error
    poll_period_s: 0.005
    diagnostics_period_s: 1.0
    lockstep: false
    auth_window_s: 5.0         # a signed input stamped further than this (sim s) from the node's clock is refused
/**/coordinator:
  ros__parameters:
    use_sim_time: true
    model: ""
    steady_state_window_s: 1.0
    y0_capture: measured+extend+fill  # y0 from measured values; a channel with none: the training mean, said (reports/impairments)
    heartbeat_timeout_s: 1.0
    search: auto
    compute_latency: "0.0"
    expected_latency: measured  # a delay-aware model: decide for switching at decision time + this
    lockstep: false
    auth_window_s: 5.0         # a signed input stamped further than this (sim s) from the node's clock is refused
/**/ibr_agent:
  ros__parameters:
    use_sim_time: true
    # dc_id: per agent, on its command line: -r __ns:=/ibr/<dc> -p dc_id:=<dc>
    in_service: true
    command_latency: "0.0"
    heartbeat_period_s: 0.1
    seed: 0
    lockstep: false
    command_window_s: 2.0      # a command stamped further than this (sim s) from the agent's clock is refused
/**/view:                      # the live view (tac view; optional in a graph)
  ros__parameters:
    use_sim_time: true
    host: 127.0.0.1            # loopback only unless allow_remote (no authentication)
    port: 8765
    allow_remote: false
    backlog: 1024              # messages queued per client (oldest dropped)
    discover_period_s: 1.0
    diagnostics_period_s: 5.0
/**/c37_server:                # IEEE C37.118.2 out: grid/pmu_batch served to a PDC (optional; README, HIL)
  ros__parameters:
    use_sim_time: true
    auth_window_s: 5.0
    pmu_config: ""
    host: 127.0.0.1
    port: 4712                 # the concentrated stream (every PMU in one frame)
    per_pmu_base_port: 0       # > 0: PMU i also on its own port (base + i)
    pdc_idcode: 65000
    format: float
    freq_format: ""
    wait_s: 0.1
    soc_offset_s: 0.0
    time_quality: 0
    diagnostics_period_s: 1.0
/**/c37_client:                # IEEE C37.118.2 in: a PMU or a PDC read into grid/pmu_batch (optional; README, HIL)
  ros__parameters:
    use_sim_time: true
    pmu_config: ""
    host: 127.0.0.1
    port: 4712
    mapping: ""                # empty: the map c37_server serves for the case (ID code = bus)
    soc_offset_s: 0.0
    per_pmu_topics: false
    backoff_s: 0.5
    backoff_max_s: 10.0
    diagnostics_period_s: 1.0
/**:
  ros__parameters:
    case: kundur   # the graph's case, for every node
