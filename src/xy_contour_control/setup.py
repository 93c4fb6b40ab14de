from setuptools import setup

package_name = "xy_contour_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name, *(f"{package_name}.{layer}" for layer in ("core", "ros", "tools")),
              f"{package_name}.tools.commands"],
    package_data={package_name: ["py.typed", "config/*.yaml", "foxglove_layout.json"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", [package_name + "/config/experiment.yaml"]),
        ("share/" + package_name + "/launch", ["launch/graph.launch.xml"]),
    ],
    # ROS packages (rclpy and the messages) come from ROS: see package.xml
    install_requires=["setuptools", "numpy", "scipy", "numba", "PyYAML", "mcap==1.6.0",
                      "mcap-ros2-support", "rosbags", "matplotlib", "foxglove-sdk",
                      "pandas", "xarray",
                      "xy_interfaces_py", "xy_graph", "xy_plant_sim"],
    zip_safe=False,
    maintainer="xy-contour developers",
    description="Contour control of an X-Y stage (M1, M2, M3) and the xyc command line",
    license="Apache-2.0",
    entry_points={"console_scripts": [
        "xyc = xy_contour_control.tools.cli:main",
        "trajectory_node = xy_contour_control.ros.trajectory_node:main",
        "coupling_node = xy_contour_control.ros.coupling_node:main",
        "axis_node = xy_contour_control.ros.axis_node:main",
        "recorder = xy_contour_control.ros.recorder_node:main",
    ]},
)
