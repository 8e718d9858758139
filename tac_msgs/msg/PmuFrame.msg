# Aligned, repaired frame of all channels at one frame time (supervisor output).
# header.stamp = frame (measurement) time.

uint8 QUALITY_OK = 0
uint8 QUALITY_LATE_ACCEPTED = 1
uint8 QUALITY_REPAIRED_STATISTICAL = 2
uint8 QUALITY_REPAIRED_MINIMAL_ERROR = 3
uint8 QUALITY_REPAIRED_DNN = 4
uint8 QUALITY_MISSING = 255

std_msgs/Header header
uint64 frame_index
string[] channel_names     # e.g. "f[14]", "p[6-7]"
float64[] values           # same order as channel_names
uint8[] quality            # one QUALITY_* per channel
uint32 repair_count
float64 worst_latency_s
string key_id               # the sender's key (tac.runtime.auth): 16 hex digits
uint8[] signature           # Ed25519 over every other field; empty: the sender runs insecure
