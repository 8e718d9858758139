# A fault applied to, or cleared from, the plant. CLEARED is the protection signal (t0).

uint8 KIND_APPLIED = 0
uint8 KIND_CLEARED = 1

std_msgs/Header header
uint64 event_id
uint8 kind
int32 bus
float64 fault_time_s
float64 clear_time_s
string key_id               # the sender's key (tac.runtime.auth): 16 hex digits
uint8[] signature           # Ed25519 over every other field; empty: the sender runs insecure
