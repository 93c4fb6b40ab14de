"""The ROS side of the contract (imports rclpy): QoS profiles and message objects
(``messages``), the lockstep node runtime every node of the graph runs on (``runtime``: the
handshake, the watchdog, the run end, spinning and the console-script body), the declaration of
the experiment's parameters as ROS parameters (``parameters``), the ROS environment of a
process (``environment``) and the one place that touches rclpy's private attributes
(``rclpy_adapter``)."""
