"""The plant's pure core: no rclpy, time and step size are arguments."""
