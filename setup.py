from glob import glob

from setuptools import find_packages, setup

package_name = "twor_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=[package_name, package_name + ".*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="twor_sim developers",
    maintainer_email="twor_sim@example.com",
    description="Exact-dynamics simulator of the 2R planar arm (Modern Robotics ch. 8) for ROS 2.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "simulator_node = twor_sim.ros.simulator_node:main",
            "gravity_compensation_node = twor_sim.ros.gravity_compensation_node:main",
            "computed_torque_node = twor_sim.ros.computed_torque_node:main",
            "viewer_node = twor_sim.ros.viewer_node:main",
            "fleet_node = twor_sim.ros.fleet_node:main",
        ],
        # The testing kit's fixture twor_arm (twor_sim.testing), for users' own tests.
        "pytest11": ["twor_sim = twor_sim.testing"],
    },
)
