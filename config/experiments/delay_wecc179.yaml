# tac experiment delay on the paper's system: WECC-179 (wNAPS), the paper's fault 157, the full
# graph (plant on the batch engine, supervisor, coordinator, 7 agents), lockstep (see delay.yaml).
# Baselines: no DC, the fixed set switched at clearing, and the fixed set on from before the
# fault, as deployed in practice.
case: wecc179
graph: config/graph/wecc179.yaml
fault_bus: 157
horizon_s: 10.0
real_time_factor: 1.0
lockstep: true
repeats: 1
delays:
  - {name: "0 s", command_latency: "0.0"}
  - {name: "149 ms", command_latency: "0.149"}
  - {name: "0.5 s", command_latency: "0.5"}
  - {name: "1 s", command_latency: "1.0"}
  - {name: "2 s", command_latency: "2.0"}
  - {name: "loss", command_latency: "{kind: fixed, value: 0.0, loss: 1.0}"}
