import shlex
from glob import glob

from setuptools import Distribution, find_packages, setup

build_scripts = Distribution().get_command_class("build_scripts")

package_name = "twor_sim"

#: The executables' first lines (scripts/*_node start ``#!python -S``; build_scripts and pip
#: rewrite that to ``#!<python> [-S]``): valid sh and Python. sh runs the interpreter on the
#: same file with -S and, where env can (GNU coreutils >= 8.31), with SIGINT and SIGTERM
#: already held: the interpreter then starts with them pending, never raising a
#: KeyboardInterrupt of its own (its handler is there from its start-up on, before any line
#: of the script), and twor_sim.ros.process.entry lets them through once its own handling is
#: set. Python reads a comment and a string. ``{python}`` sets ``p``, the interpreter: the one
#: that ran setup.py (colcon, ``setup.py install``); in a wheel (pip install, pip install -e),
#: where pip would write ``#!<python>`` for ``#!python -S`` and drop the -S, the one beside the
#: script (a venv's bin/), else python3 from PATH.
SH_HEADER = """#!/bin/sh
"true" '''\\'
{python}
env --block-signal=INT true 2>/dev/null && exec env --block-signal=INT --block-signal=TERM "$p" -S "$0" "$@"
exec "$p" -S "$0" "$@"
'''
"""
WHEEL_PYTHON = ('d=${0%/*}; p=python3; '
                'for c in "$d/python3" "$d/python"; do [ -x "$c" ] && p=$c && break; done')


class BuildScripts(build_scripts):
    """build_scripts, each executable (``#!python -S``) started through :data:`SH_HEADER`:
    with the interpreter given (``executable``, colcon's and ``setup.py install``'s: the one
    running setup.py), or, building a wheel (``executable`` is then "python"), found at run
    time. (setuptools >= 7x writes ``#!python -S`` here whatever ``executable`` is, and
    nothing later replaces it but pip: colcon's executables could not be run.)"""

    def copy_scripts(self):
        outfiles, updated = super().copy_scripts()
        for script in outfiles:
            with open(script) as f:
                first, rest = f.readline(), f.read()
            if not (first.startswith("#!") and "python" in first and first.rstrip().endswith(" -S")):
                continue
            find = WHEEL_PYTHON if self.executable == "python" else f"p={shlex.quote(self.executable)}"
            with open(script, "w") as f:
                f.write(SH_HEADER.format(python=find) + rest)
        return outfiles, updated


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
    # core's RK4 compiled for the vector env (without it each arm steps in Python, the same floats).
    # [sb3]: Stable-Baselines3 (and torch) for twor_sim.gym.SB3VecEnv and examples/learn_reach.py;
    # matplotlib for the example's picture.
    extras_require={"gym": ["gymnasium>=1.0", "numba>=0.61"],
                    "sb3": ["gymnasium>=1.0", "numba>=0.61", "stable-baselines3>=2.4", "matplotlib>=3.8"]},
    zip_safe=True,
    maintainer="twor_sim developers",
    maintainer_email="twor_sim@example.com",
    description="Exact-dynamics simulator of the 2R planar arm (Modern Robotics ch. 8) for ROS 2.",
    license="Apache-2.0",
    tests_require=["pytest"],
    # The executables (to lib/twor_sim, setup.cfg): small scripts that hold SIGINT and SIGTERM
    # first and set the signal handling (twor_sim.ros.process.entry) before importing rclpy and the
    # node; not console_scripts (see scripts/).
    scripts=sorted(glob("scripts/*_node")),
    cmdclass={"build_scripts": BuildScripts},
    entry_points={
        # The testing kit's fixture twor_arm (twor_sim.testing), for users' own tests.
        "pytest11": ["twor_sim = twor_sim.testing"],
    },
)
