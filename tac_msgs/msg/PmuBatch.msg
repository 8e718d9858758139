# Every PMU sample the network delivered during one plant step, in one message: a concentrator's
# output (IEEE C37.118.2 data frames carry one block per PMU), so a receiver takes one message
# per step instead of one per sample (55 PMUs x 60 fps on WECC-179). Not aligned: samples are
# as they arrived (late, out of order, asynchronous stamps), exactly those the per-PMU topics
# carry at the same step; the supervisor aligns and repairs.
# Columnar: entry i of each per-sample array is sample i, with PmuSample's fields and meaning;
# its flows are flow_ids / flow_mw[sum(flow_count[:i]) : sum(flow_count[:i + 1])].
std_msgs/Header header     # stamp: sim time of delivery (the end of the step); frame_id "grid"
string[] pmu_ids
int32[] stamp_sec          # measurement time on the PMU clock (PmuSample.header.stamp)
uint32[] stamp_nanosec
uint64[] seq
int32[] bus
float64[] frequency_hz
float64[] rocof_hz_s
float64[] voltage_pu
float64[] voltage_angle_rad
uint16[] stat              # PmuSample.STAT_* bits
uint16[] flow_count        # flows metered by sample i
string[] flow_ids          # all samples' flows, concatenated
float64[] flow_mw
string key_id               # the sender's key (tac.runtime.auth): 16 hex digits
uint8[] signature           # Ed25519 over every other field; empty: the sender runs insecure
