"""Contour control of an X-Y PMLSM stage (Wang et al., IEEE Access 2022), in three layers,
each importing only from the layers below (and from ``xy_interfaces_py`` and
``xy_plant_sim``):

* ``core/``: the pure core, no rclpy: control laws (M1/M2 cascade, M3 LADRC + LESO, the
  coupling law), trajectories, contour error, metrics, the offline simulator and its trace,
  the CEAM model, the Routh test and the stability gate;
* ``ros/``: the ROS shell: the nodes (axis, coupling, trajectory, recorder), the bag writer
  the recorder uses and the graph runners;
* ``tools/``: the ``xyc`` command line, scoring from a bag, bag reading and trace rebuild,
  inspection, plots and reports.
"""
