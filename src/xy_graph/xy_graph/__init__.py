"""The runtime of the node graph: what runs the nodes, not what they agree on.

* ``core/`` (pure, no rclpy): the run's phases and their transitions (``phases``), the
  watchdog (``watchdog``), the message-integrity gate (``integrity``), the ROS domain lease
  and shared-memory clean-up (``domains``), the environment of a ROS process
  (``environment``);
* ``ros/`` (rclpy): the managed lockstep node every node of the graph is (``node``), the
  declaration of the experiment's parameters on a node (``parameters``), the launcher that
  runs a graph and manages its nodes' lifecycle (``launcher``), and the one adapter to
  rclpy's private attributes (``rclpy_adapter``).

It imports ``xy_interfaces_py`` and is imported by the two node packages.
"""
