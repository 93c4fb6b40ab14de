"""The pure core of contour control (no rclpy; time and step size are arguments).

Control laws: ``cascade`` (M1/M2 axis loop), ``ladrc`` (M3 axis loop), ``coupling`` (CCC/APC)
with ``guard`` (non-finite inputs) and ``tuning`` / ``gains`` (the paper's rules). Paths and
errors: ``trajectory``, ``contour``, ``metrics``. Runs: ``experiment`` (the core objects of an
experiment and the one loader with every check), ``simulator`` (the offline loop) and ``trace``
(its per-step record). Analysis: ``ceam`` (the coupled model), ``routh``, ``stability`` (the
gate).
"""
