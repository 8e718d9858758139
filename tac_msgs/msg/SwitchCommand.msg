# Coordinator -> IBR agent: switch this damping controller on (q = 1) or off (q = 0).
std_msgs/Header header
uint64 decision_id
string dc_id
float64 q
# Authentication (tac.runtime.auth): the coordinator's Ed25519 signature over key_id, decision_id,
# dc_id, q and header.stamp; agents refuse an unsigned, forged, altered, replayed or stale command.
string key_id              # 16 hex digits: SHA-256 of the raw public key, first 8 bytes
uint8[] signature          # 64 bytes; empty when the coordinator runs insecure
