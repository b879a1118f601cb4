"""A real colcon build installs the layout that ``ros2 run`` and ``ros2 launch`` rely on; the
executables, installed by colcon, ``pip install`` or ``pip install -e``, take a SIGINT or
SIGTERM at any moment after exec without a traceback (issue 35)."""

import os
import signal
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


# ------------------------------------------------ the executables from exec on (issue 35)
#: Signals 0-0.5 s after exec per install in the suite (``TWOR_SIM_EARLY_STOPS``); the
#: stop_stress test below sends 100 (bench: ``python -m bench.stops --early 100``).
EARLY_STOPS = int(os.environ.get("TWOR_SIM_EARLY_STOPS", "8"))


@pytest.fixture(scope="session", params=[False, True], ids=["pip", "pip-e"])
def pip_installed(request, tmp_path_factory):
    """This checkout installed by ``pip install`` (and ``pip install -e``) into a new venv
    that has the test venv's packages (bench.stops.pip_install): (its bin/, the env)."""
    from bench.stops import pip_install

    return pip_install(tmp_path_factory.mktemp("pip_venv") / "venv", editable=request.param)


@pytest.fixture
def hog():
    from bench.stops import cpu_hog

    with cpu_hog(2) as h:
        yield h


def _early(bindir, env, count, what):
    import random

    from bench.stops import early_stops

    seed = int(os.environ.get("TWOR_SIM_STOP_SEED") or random.SystemRandom().randrange(1 << 30))
    stops = early_stops(bindir, env, count, seed)
    bad = [s for s in stops if s.bad]
    lines = "\n".join(f"{s.line()}\n{s.output[-800:]}" for s in bad[:5])
    assert not bad, (f"{what}: {len(bad)} of {count} early stops not clean "
                     f"(TWOR_SIM_STOP_SEED={seed}):\n{lines}")
    return stops


def test_pip_installed_executables_run_python_S_with_the_signals_held_until_their_handling_is_set(
        pip_installed):
    """pip writes ``#!<python>`` for the scripts' ``#!python -S``: the wheel's scripts start
    through sh (setup.py's SH_HEADER), which runs the interpreter beside them with -S, the
    signals held; once up, the node holds none and catches both, and a SIGINT is a clean stop."""
    import subprocess

    from conftest import stop_cleanly

    bindir, env = pip_installed
    exe = bindir / "simulator_node"
    assert exe.read_text().startswith("#!/bin/sh\n")
    proc = subprocess.Popen([str(exe)], env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()  # the start-up log line (bounded: it logs or exits)
        assert "simulating 2R arm" in line, line
        cmdline = Path(f"/proc/{proc.pid}/cmdline").read_bytes().split(b"\0")
        assert cmdline[1:3] == [b"-S", str(exe).encode()], cmdline
        status = dict(row.split(":\t", 1) for row in Path(f"/proc/{proc.pid}/status").read_text().splitlines()
                      if ":\t" in row)
        both = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
        assert int(status["SigBlk"], 16) & both == 0, status["SigBlk"]  # let through
        assert int(status["SigCgt"], 16) & both == both, status["SigCgt"]  # and caught
    finally:
        stop_cleanly(proc, name="simulator_node")


@pytest.mark.ros
def test_a_signal_at_any_moment_after_exec_of_the_pip_installed_executables_is_no_traceback(pip_installed,
                                                                                           hog):
    """SIGINT or SIGTERM 0-0.5 s after exec, under a CPU hog on both cores (mostly during
    the start-up): exit 0, or the signal's default death, without a word, when it came
    before any code of the executable's own held or caught it (bench.stops.EarlyStop.bad)."""
    bindir, env = pip_installed
    _early(bindir, env, EARLY_STOPS, "pip-installed")


@pytest.mark.ros
def test_a_signal_at_any_moment_after_exec_of_the_colcon_installed_executables_is_no_traceback(
        colcon_install, hog):
    from bench.stops import installed_env

    bindir = colcon_install / "lib" / "twor_sim"
    _early(bindir, installed_env(colcon_install), EARLY_STOPS, "colcon-installed")


@pytest.mark.ros
@pytest.mark.stop_stress
@pytest.mark.timeout(1200)
def test_a_hundred_signals_after_exec_of_the_pip_installed_executables_none_a_traceback(pip_installed,
                                                                                        hog):
    """The issue's figure: 100 SIGINT/SIGTERM at random 0-0.5 s after exec, under the hog."""
    bindir, env = pip_installed
    stops = _early(bindir, env, 100, "pip-installed")
    print(f"{sum(s.returncode == 0 for s in stops)} of 100 exit 0, the rest the signal's default death "
          "before the executable's own code")
