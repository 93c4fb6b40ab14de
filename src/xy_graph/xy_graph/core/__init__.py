"""The pure parts of the runtime (no rclpy)."""
