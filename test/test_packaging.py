"""A real colcon build installs the layout that ``ros2 run`` and ``ros2 launch`` rely on."""

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent


def test_ament_index_marker(colcon_install):
    assert (colcon_install / "share/ament_index/resource_index/packages/twor_sim").is_file()


def test_package_xml_and_config_installed(colcon_install):
    share = colcon_install / "share/twor_sim"
    root = ET.parse(share / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "twor_sim"
    assert root.find("export/build_type").text == "ament_python"
    exec_deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "python3-numpy", "sensor_msgs", "std_msgs", "std_srvs", "rosgraph_msgs",
            "trajectory_msgs"} <= exec_deps
    assert (share / "config/twor_sim.yaml").is_file()
    assert (share / "config/ros2_controllers.yaml").is_file()


@pytest.mark.parametrize("exe", ["simulator_node", "gravity_compensation_node", "computed_torque_node",
                                 "viewer_node"])
def test_executables_installed_where_ros2_run_looks(colcon_install, exe):
    path = colcon_install / "lib/twor_sim" / exe
    assert path.is_file() and os.access(path, os.X_OK)


def test_launch_file_installed(colcon_install):
    assert (colcon_install / "share/twor_sim/launch/twor_sim.launch.py").is_file()
    assert (colcon_install / "share/twor_sim/launch/twor_sim_ros2_control.launch.py").is_file()


def test_installed_python_package_is_importable_without_the_repo(colcon_install):
    import subprocess
    import sys

    from conftest import installed_env

    env = installed_env(colcon_install)
    out = subprocess.run([sys.executable, "-c", "import twor_sim.model.dynamics as d; print(d.__file__)"],
                         cwd="/", env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert str(colcon_install) in out.stdout


def test_urdf_installed(colcon_install):
    assert (colcon_install / "share/twor_sim/urdf/twor_arm.urdf").is_file()


def test_only_the_twor_sim_package_is_installed(colcon_install):
    """Nothing else from the source tree (bench/, test/) lands in site-packages."""
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    top = {p.name for p in site.iterdir() if p.is_dir() and not p.name.endswith(("-info", "__pycache__"))}
    assert top == {"twor_sim"}


def test_install_setup_bash_puts_the_package_on_the_paths(colcon_install):
    """The README's `source install/setup.bash` (colcon-bash): in a fresh bash, away from
    the repo and without PYTHONPATH, the installed package imports and ament finds it."""
    import subprocess
    import sys

    setup = colcon_install.parent / "setup.bash"
    assert setup.is_file()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    script = (f"source {setup} && {sys.executable} -c 'import os, twor_sim; "
              "print(twor_sim.__file__); print(os.environ[\"AMENT_PREFIX_PATH\"])'")
    out = subprocess.run(["bash", "-c", script], cwd="/", env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    module, prefixes = out.stdout.splitlines()[-2:]
    assert module.startswith(str(colcon_install))
    assert str(colcon_install) in prefixes.split(":")
