# Lockstep (tac.runtime.lockstep), peer -> plant (the coordinator also reads the supervisor's):
# the peer has handled tick `tick_seq` of run `run_id`, and how many messages it has received
# and sent so far. A peer's later ack supersedes its earlier ones. Counts a role does not keep
# are 0.
uint8 ROLE_SUPERVISOR = 1
uint8 ROLE_COORDINATOR = 2
uint8 ROLE_AGENT = 3

std_msgs/Header header        # stamp: t_s rounded to ns; frame_id: the role (agent:<dc_id>)
uint8 role
string dc_id                  # ROLE_AGENT: its DC; empty for the other roles
uint64 run_id                 # the run of the tick acked
uint64 tick_seq               # the tick acked
float64 t_s                   # its sim time
uint64 samples_received       # supervisor: PMU samples received (batched or not, dropped ones too)
uint64 frames_sent            # supervisor: PmuFrames published
uint64 events_received        # coordinator: FaultEvents received
uint64 frames_received        # coordinator: PmuFrames received
uint64 decisions_sent         # coordinator: decisions sent (each: one SwitchCommand per DC)
uint64 commands_received      # agent: SwitchCommands received
uint64 applied_decision_id    # agent: decision its applied q came from (0: none)
float64 next_due_s            # agent: due time of its next queued command (inf: none)
