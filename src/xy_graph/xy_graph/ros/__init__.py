"""The rclpy parts of the runtime: the managed lockstep node and the launcher."""
