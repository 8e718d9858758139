# IBR agent -> plant and coordinator: applied q, in-service flag, heartbeat.
std_msgs/Header header
string dc_id
float64 applied_q
bool in_service
uint64 decision_id          # decision the applied q came from (0: none yet)
float64 p_osc_pu
float64 p_ref_pu
float64 command_latency_s   # measured from SwitchCommand stamp to application
string key_id               # the sender's key (tac.runtime.auth): 16 hex digits
uint8[] signature           # Ed25519 over every other field; empty: the sender runs insecure
