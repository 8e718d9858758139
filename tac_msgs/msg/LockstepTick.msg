# Lockstep (tac.runtime.lockstep), plant -> supervisor, coordinator, agents: the plant has done
# step `seq` and holds until every peer has acked it (LockstepAck). The plant republishes the
# same tick while it waits; a peer answers a repeat with its ack again and never handles a tick
# twice. A tick of another run_id is foreign and dropped.
std_msgs/Header header   # stamp: t_s rounded to ns (for tools); frame_id "grid"
uint64 run_id            # this plant run (random, non-zero)
uint64 seq               # 0 before the first step, then +1 per step
float64 t_s              # sim time after the step (exact; the barrier compares this)
uint64 samples_total     # PMU samples the plant has published so far (each once: PmuBatch entries)
uint64 events_total      # FaultEvents the plant has published so far
