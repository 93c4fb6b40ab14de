"""What every xy-contour package and node agrees on.

Pure Python (no rclpy), the bottom of the layers:

* ``errors``: the exception types and exit codes; ``checks``: guards NaN cannot pass;
* ``parameters``: the declarative parameter machinery and the ROS 2 params-file format;
* ``config``: every parameter of an experiment, declared once as a field of a frozen section
  dataclass (Table 2's values are the plant's defaults), and the typed configuration built from
  a params file: the schema of the one params file every node and ``xyc sim`` read;
* ``contract``: topic names, message types and one write/read pair per topic;
* ``stepping``: matching inputs by stamp; ``topology``: the node graph as one table.

``ros/`` is the ROS side of the contract (imports rclpy): QoS and message objects. The node
runtime, the launcher and the domain lease are ``xy_graph``'s.
"""
