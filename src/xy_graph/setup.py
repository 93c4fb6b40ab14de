from setuptools import setup

package_name = "xy_graph"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name, f"{package_name}.core", f"{package_name}.ros"],
    package_data={package_name: ["py.typed", "fastdds.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "xy_interfaces_py"],
    zip_safe=True,
    maintainer="xy-contour developers",
    description="xy-contour's node runtime: managed lockstep nodes, the launcher, domains",
    license="Apache-2.0",
)
