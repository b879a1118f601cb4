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
        # config/fastdds_discovery.xml: the discovery profile (twor_sim.discovery finds it here).
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    # twor_sim.gym (the Gymnasium envs): optional, the core never imports it. numba: the
    # vector env's compiled RK4 (without it the env runs its numpy kernel, the same floats).
    extras_require={"gym": ["gymnasium>=1.0", "numba>=0.61"]},
    zip_safe=True,
    maintainer="twor_sim developers",
    maintainer_email="twor_sim@example.com",
    description="Exact-dynamics simulator of the 2R planar arm (Modern Robotics ch. 8) for ROS 2.",
    license="Apache-2.0",
    tests_require=["pytest"],
    # The executables (to lib/twor_sim, setup.cfg): small scripts that set the signal handling
    # (twor_sim.ros.process.entry) before importing rclpy and the node; not console_scripts (see scripts/).
    scripts=sorted(glob("scripts/*_node")),
    entry_points={
        # The testing kit's fixture twor_arm (twor_sim.testing), for users' own tests.
        "pytest11": ["twor_sim = twor_sim.testing"],
    },
)
