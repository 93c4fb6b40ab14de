"""Contour control of an X-Y PMLSM stage: the pure core.

``trajectory`` (references), ``contour`` (contour error), ``tuning`` (gain rules),
``cascade`` (M1/M2 axis loops), ``ladrc`` (M3 axis loop), ``coupling`` (CCC/APC), ``metrics``
(eqs. 43-46), ``config`` (the experiment's parameters) and ``simulator`` (the offline loop).
No module here imports rclpy.
"""
