"""The control package's ROS shell (imports rclpy): one node per file, each a thin layer that
parses its inputs with the contract, steps a core object and publishes, plus the bag writer the
recorder uses (``bag_writer``) and the runners that start the whole graph (``graph``)."""
