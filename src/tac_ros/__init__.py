"""rclpy glue the TAC nodes need (parameters, effects, messages, /diagnostics, lockstep wire,
keys, QoS): with the node packages, the only place importing rclpy. The user tools built on the
nodes are tac_tools."""
