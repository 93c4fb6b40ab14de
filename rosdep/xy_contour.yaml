# rosdep keys for what the rosdistro lacks (Ubuntu 24.04, ROS 2 Jazzy), installed with pip
# at the versions requirements.txt pins. Use: add the line
#   yaml file:///PATH/TO/xy-contour/rosdep/xy_contour.yaml
# to /etc/ros/rosdep/sources.list.d/50-xy-contour.list, then `rosdep update` and
# `rosdep install --from-paths src --ignore-src -y`.
python3-numba:
  ubuntu:
    pip:
      packages: [numba==0.68.1]
python3-mcap:
  ubuntu:
    pip:
      packages: [mcap==1.6.0]
python3-mcap-ros2-support:
  ubuntu:
    pip:
      packages: [mcap-ros2-support==0.6.0]
python3-rosbags:
  ubuntu:
    pip:
      packages: [rosbags==0.11.9]
python3-foxglove-sdk:
  ubuntu:
    pip:
      packages: [foxglove-sdk==0.30.3]
python3-xarray:
  ubuntu:
    pip:
      packages: [xarray==2026.9.0]
