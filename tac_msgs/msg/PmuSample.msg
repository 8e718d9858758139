# One synchrophasor measurement of one PMU (IEEE C37.118.2-like).
# header.stamp = measurement time (PMU clock, may carry skew); header.frame_id = PMU id.

# STAT word bits (subset of C37.118.2)
uint16 STAT_DATA_INVALID = 32768   # bit 15: data error
uint16 STAT_PMU_ERROR = 16384      # bit 14
uint16 STAT_SYNC_LOST = 8192       # bit 13: PMU not time-synchronised
uint16 STAT_SORT_BY_ARRIVAL = 4096 # bit 12: data sorted by arrival, not by timestamp

std_msgs/Header header
uint64 seq
int32 bus
float64 frequency_hz
float64 rocof_hz_s
float64 voltage_pu
float64 voltage_angle_rad
string[] flow_ids          # lines metered at this PMU, e.g. "6-7"
float64[] flow_mw          # active-power flow on each, same order
uint16 stat
