<?xml version="1.0"?>
<!-- The node graph of scripts/run_experiment.sh for a full ROS 2 install (`ros2 launch
     xy_contour_control graph.launch.xml bag:=runs/my_run run_id:=r0123456789ab`): one process
     per node of xy_interfaces_py.topology.GRAPH, in its start order, each with the params file
     and its own parameters. Each node configures and activates itself (graph.autostart); the
     plant steps once every other node announced itself. Give every run a fresh run_id (a
     letter first): the nodes use only messages of their own run. Unlike `xyc graph`, ros2
     launch leases no domain: set ROS_DOMAIN_ID to one nobody uses, and
     ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. A test checks this file against the topology. -->
<launch>
  <arg name="params_file" default="$(find-pkg-share xy_contour_control)/config/experiment.yaml"/>
  <arg name="bag" default="runs/launch"/>
  <arg name="run_id" default="rlaunch"/>
  <arg name="live_view_port" default="-1"/>
  <node pkg="xy_contour_control" exec="recorder" name="recorder" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
    <param name="bag.path" value="'$(var bag)'"/>
    <param name="graph.live_view_port" value="$(var live_view_port)"/>
  </node>
  <node pkg="xy_contour_control" exec="trajectory_node" name="trajectory_node" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
  </node>
  <node pkg="xy_contour_control" exec="coupling_node" name="coupling_node" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
  </node>
  <node pkg="xy_contour_control" exec="axis_node" name="axis_x" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
    <param name="axis" value="'x'"/>
  </node>
  <node pkg="xy_contour_control" exec="axis_node" name="axis_y" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
    <param name="axis" value="'y'"/>
  </node>
  <node pkg="xy_plant_sim" exec="plant_node" name="plant" output="screen">
    <param from="$(var params_file)"/>
    <param name="graph.run_id" value="'$(var run_id)'"/>
  </node>
</launch>
