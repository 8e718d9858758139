# PMU impairments for the plant's streams (tac.pmu.PmuFleetConfig): shared defaults, optional
# per-PMU overrides under `pmus` (by pmu_id). Placement (bus, metered lines) comes from the case.
seed: 7
defaults:
  fps: 60
  noise: {frequency: 0.0005, rocof: 0.01, vm: 0.001, va: 0.001, p: 0.5}
  drop_prob: 0.2
  burst: {p_enter: 0.01, p_exit: 0.3, loss_bad: 0.9}
  latency: {kind: uniform, low: 0.005, high: 0.06}
  nan_prob: 0.001
pmus: []
