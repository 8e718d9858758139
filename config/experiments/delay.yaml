# tac experiment delay: the closed loop under growing total delay tau_b (coordinator -> DC),
# against no DC and the fixed set. Each delay is injected as the agents' command latency (sim
# time); "loss" drops every command. Run twice with `repeats: 2` to check reproducibility.
# lockstep: every node's `lockstep` parameter (tac.runtime.lockstep): the plant holds after each
# step until the supervisor, coordinator and agents have acked it, so a command is applied at
# exactly its due step and the same seed gives the same run, whatever the machine's load.
case: kundur
graph: config/graph/kundur.yaml
fault_bus: 8
horizon_s: 10.0
real_time_factor: 1.0
lockstep: true
repeats: 2
delays:
  - {name: "0 s", command_latency: "0.0"}
  - {name: "149 ms", command_latency: "0.149"}
  - {name: "0.5 s", command_latency: "0.5"}
  - {name: "1 s", command_latency: "1.0"}
  - {name: "2 s", command_latency: "2.0"}
  - {name: "loss", command_latency: "{kind: fixed, value: 0.0, loss: 1.0}"}
