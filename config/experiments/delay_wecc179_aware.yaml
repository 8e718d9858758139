# tac experiment delay with the delay-aware surrogate (models/wecc179/delay-aware: the switching
# delay is one of its inputs; reports/learn/regenerate_wecc179_delay.sh): the graph and fault of
# delay_wecc179.yaml, the coordinator told the command latency of each run (expected_latency),
# so that it decides for switching at its decision time + that latency after clearing. Compare
# reports/delay/wecc179 (the delay-blind shipped model) with reports/delay/wecc179-aware.
case: wecc179
graph: config/graph/wecc179.yaml
model: models/wecc179/delay-aware
fault_bus: 157
horizon_s: 10.0
real_time_factor: 1.0
lockstep: true
repeats: 1
delays:
  - {name: "0 s", command_latency: "0.0", expected_latency: "0.0"}
  - {name: "149 ms", command_latency: "0.149", expected_latency: "0.149"}
  - {name: "0.5 s", command_latency: "0.5", expected_latency: "0.5"}
  - {name: "1 s", command_latency: "1.0", expected_latency: "1.0"}
  - {name: "2 s", command_latency: "2.0", expected_latency: "2.0"}
  - {name: "loss", command_latency: "{kind: fixed, value: 0.0, loss: 1.0}", expected_latency: "0.0"}
