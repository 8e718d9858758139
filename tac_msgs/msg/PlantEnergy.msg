# The running plant's oscillation energy after each step (tac.runtime.energy_live): what a live
# view plots as E(t)/E(t0). t0 is the last fault clearing (the protection signal).

std_msgs/Header header   # stamp: sim time of the step; frame_id "grid"
float64 energy           # E(t) = sum_j H_j w_s (w_j - w_COI)^2 (eq. 1)
float64 energy_t0        # E(t0): the first step at or after the last clearing; NaN before any
float64 ratio            # E(t) / E(t0); NaN before any clearing
float64 t0_s             # that clearing time (sim s); NaN before any
