"""rclpy glue shared by the TAC nodes (the only place besides the node packages importing rclpy)."""
