from setuptools import setup

package_name = "xy_interfaces_py"

setup(
    name=package_name,
    version="0.1.0",
    packages=[package_name, f"{package_name}.ros"],
    package_data={package_name: ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools", "PyYAML"],
    zip_safe=True,
    maintainer="xy-contour developers",
    description="xy-contour contract: parameters, typed configuration, topics, topology",
    license="Apache-2.0",
)
