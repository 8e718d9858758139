# Coordinator -> IBR agent: switch this damping controller on (q = 1) or off (q = 0).
std_msgs/Header header
uint64 decision_id
string dc_id
float64 q
