"""The contract shared by every xy-contour package.

``errors`` holds the exception types, ``parameters`` the declarative parameter machinery and the
ROS 2 params-file reader. Nothing here imports rclpy.
"""
