"""Simulation of the X-Y PMLSM stage.

``core/`` is pure (no rclpy): one axis (``pmlsm``), the disturbance scenarios (``disturbance``)
and the two axes with their encoders (``plant``). ``ros/`` holds ``plant_node``, the node that
integrates the plant in the graph and owns simulated time.
"""
