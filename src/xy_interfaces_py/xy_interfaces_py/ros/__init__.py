"""The ROS side of the contract (imports rclpy): QoS profiles and message objects
(``messages``). The runtime the nodes run on is ``xy_graph``'s."""
