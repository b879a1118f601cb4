"""Test harness: network rule, ROS contexts, and waiting on conditions (never sleeps).

DDS traffic stays on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and each pytest
run takes a ROS_DOMAIN_ID of its own (TWOR_SIM_TEST_DOMAIN_ID overrides), so concurrent
runs on one machine never hear each other. Set here, before anything imports rclpy. The
domain is claimed with :func:`twor_sim.testing.claim_domain_id` (an flock per id), from the
same pool as the testing kit's arms, which the suite loads as a plugin (fixture ``twor_arm``).
"""

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # oracles, conftest helpers
sys.path.insert(1, str(Path(__file__).resolve().parent.parent))  # twor_sim and bench from the source tree

import bench  # noqa: E402,F401  (SIGINT at its default for every process the suite starts: bench/__init__.py)
from twor_sim import testing as twor_testing  # noqa: E402  (lazy: no ROS imported)

# The kit's plugin (fixture twor_arm), unless pip/colcon installed it already (entry point);
# ci_guard: under CI=true a skip is a failure, unless it says where the test runs instead.
pytest_plugins = [*twor_testing.plugins_unless_installed(), "ci_guard"]
# The session's domain: one flock from the same pool as the kit's arms (held until exit).
_SESSION_DOMAIN = None if os.environ.get("TWOR_SIM_TEST_DOMAIN_ID") else twor_testing.claim_domain_id()
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = os.environ.get("TWOR_SIM_TEST_DOMAIN_ID") or str(_SESSION_DOMAIN.id)
# The project's discovery profile (0.5 s announcements: a late match <= ~0.9 s, not 3 s), for the
# tests' own participants and every process they start, unless the caller named a profile.
from twor_sim import discovery  # noqa: E402

DISCOVERY_ADDED = discovery.apply()

import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture
def ros_context():
    """A fresh rclpy Context, initialised for one test and shut down after it."""
    rclpy = pytest.importorskip("rclpy")
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        yield ctx
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


@pytest.fixture
def executor(ros_context):
    """A SingleThreadedExecutor on the test's own context; nodes added to it are
    destroyed after the test."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


def wait_until(predicate: Callable[[], bool], timeout: float = 10.0, what: str = "condition",
               poll: Callable[[], None] = lambda: time.sleep(0.01)) -> None:
    """Until ``predicate()`` is true, ``poll()`` (by default: a 10 ms pause for other
    threads); fail the test after ``timeout`` s, saying ``what`` it waited for."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        poll()


def spin_until(executor, predicate: Callable[[], bool], timeout: float = 10.0,
               what: str = "condition") -> None:
    """Spin ``executor`` until ``predicate()`` is true; fail the test after ``timeout`` s."""
    wait_until(predicate, timeout, what, poll=lambda: executor.spin_once(timeout_sec=0.01))


REPO = Path(__file__).resolve().parent.parent
_NOT_SOURCE = {".venv", ".git", "build", "install", "log", "__pycache__", ".pytest_cache", ".hypothesis"}


@pytest.fixture(scope="session")
def colcon_install(tmp_path_factory):
    """The package built and installed by a real ``colcon build`` into a temporary
    workspace (once per session). Returns the package's install prefix
    (``<ws>/install/twor_sim``), laid out as ``ros2 run`` / ``ros2 launch`` expect."""
    import shutil
    import subprocess

    venv_bin = str(Path(sys.executable).parent)
    if shutil.which("colcon", path=venv_bin) is None and shutil.which("colcon") is None:
        pytest.fail("colcon is not installed (see requirements-test.txt)")
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, ws / "src" / "twor_sim",
                    ignore=lambda d, names: [n for n in names if n in _NOT_SOURCE or n.endswith(".egg-info")])
    colcon = shutil.which("colcon", path=str(Path(sys.executable).parent)) or "colcon"
    # The README's command (`colcon build --packages-select twor_sim`: colcon-package-selection),
    # with the workspace's paths spelled out.
    proc = subprocess.run(
        [colcon, "--log-base", str(ws / "log"), "build", "--packages-select", "twor_sim",
         "--base-paths", str(ws / "src"), "--build-base", str(ws / "build"),
         "--install-base", str(ws / "install")],
        cwd=ws, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        pytest.fail(f"colcon build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return ws / "install" / "twor_sim"


def installed_env(prefix: Path) -> dict:
    """Environment for running the installed executables as ``ros2 run`` would (what
    ``install/setup.sh`` adds: PYTHONPATH and AMENT_PREFIX_PATH), without the repo on
    the path, so the test proves the installed copy works."""
    env = dict(os.environ)
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env["PYTHONPATH"] = str(site)
    before = env.get("AMENT_PREFIX_PATH")
    env["AMENT_PREFIX_PATH"] = f"{prefix}:{before}" if before else str(prefix)
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def start_installed(colcon_install, tmp_path):
    """``start_installed(executable, *params)`` runs an installed executable as ``ros2 run``
    would, with ``-p`` for each ``name:=value`` (``__ns:=/x`` is a remap); every process
    still running after the test is killed by its pid."""
    import subprocess

    procs: list = []
    env = installed_env(colcon_install)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"]

    def start(executable: str, *params: str):
        cmd = [str(colcon_install / "lib" / "twor_sim" / executable), "--ros-args"]
        for p in params:
            cmd += ["-r", p] if p.startswith("__ns:=") else ["-p", p]
        proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=20.0)


def _communicate(proc, timeout: float, failure: str) -> tuple[str, str]:
    """``proc.communicate()`` within ``timeout`` s; past it, ``proc`` is killed and the test
    fails with ``failure`` and the end of its stderr."""
    import subprocess

    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
        pytest.fail(f"{failure}:\n{err[-2000:]}")


def stop_cleanly(proc, sig=None, timeout: float = 20.0, name: str = "process") -> tuple[str, str]:
    """Send ``sig`` (default SIGINT) to a ``subprocess.Popen`` started with text pipes and
    assert it exits cleanly: within ``timeout`` s, status 0, no traceback. Returns
    (stdout, stderr)."""
    import signal

    sig = signal.SIGINT if sig is None else sig
    proc.send_signal(sig)
    out, err = _communicate(proc, timeout, f"{name} did not exit within {timeout} s of {sig.name}")
    assert proc.returncode == 0, f"{name} exited {proc.returncode} on {sig.name}:\n{err[-2000:]}"
    assert "Traceback" not in err and "Traceback" not in out, f"{name}:\n{err[-2000:]}"
    return out, err


def refusal(proc, node: str, timeout: float = 60.0) -> str:
    """Wait for ``proc`` (a ``subprocess.Popen`` with text pipes: an executable given invalid
    parameters) to exit, and assert that it refused to start as every node does: exit status
    2, no traceback, and on stderr the one line ``[<node>] invalid configuration: <reason>``.
    Returns the reason."""
    out, err = _communicate(proc, timeout, f"{node} given invalid parameters did not exit within {timeout} s")
    assert proc.returncode == 2, err
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = [line for line in err.splitlines() if line.strip()]
    prefix = f"[{node}] invalid configuration: "
    assert len(lines) == 1 and lines[0].startswith(prefix), err
    return lines[0][len(prefix):]


# ------------------------------------------------------------------ real ROS (issue 28)
#: Where .ci/run builds ../shared/ros-src/build.sh's overlay (outside the checkout).
ROS_OVERLAY_CACHE = Path.home() / ".cache" / "twor_sim" / "ros-overlay"
OVERLAY_BUILD = REPO.parent / "shared" / "ros-src" / "build.sh"


def find_ros_setup() -> Path | None:
    """The script that makes a ROS install usable (``source`` it): ``$TWOR_SIM_ROS_SETUP``,
    else the overlay cache's ``env.sh`` (a complete build), else the newest
    ``/opt/ros/*/setup.bash`` (an apt install); None where there is none."""
    given = os.environ.get("TWOR_SIM_ROS_SETUP")
    if given:
        return Path(given)
    if (ROS_OVERLAY_CACHE / ".complete").is_file() and (ROS_OVERLAY_CACHE / "env.sh").is_file():
        return ROS_OVERLAY_CACHE / "env.sh"
    apt = sorted(Path("/opt/ros").glob("*/setup.bash"))
    return apt[-1] if apt else None


def _no_ros(reason: str):
    """Skip (a machine without ROS), but fail in CI where the overlay is meant to be built."""
    if os.environ.get("CI") == "true" and OVERLAY_BUILD.is_file():
        pytest.fail(f"{reason} (CI=true and {OVERLAY_BUILD} exists: .ci/run should have built it)")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def ros_setup() -> Path:
    """The ROS install the ``real_ros`` tests use (:func:`find_ros_setup`); skips where none
    is found, fails under ``CI=true`` when ../shared/ros-src/build.sh exists."""
    setup = find_ros_setup()
    if setup is None:
        _no_ros("no ROS install found (set TWOR_SIM_ROS_SETUP to its setup script, or build the "
                f"overlay: bash {OVERLAY_BUILD} {ROS_OVERLAY_CACHE})")
    if not setup.is_file():
        _no_ros(f"ROS setup script {setup} does not exist")
    return setup


def ros_shell_env() -> dict:
    """This process's environment without the test venv and the source tree on the paths
    (a user's shell before ``source``), ``ROS_AUTOMATIC_DISCOVERY_RANGE``/``ROS_DOMAIN_ID`` kept."""
    env = dict(os.environ)
    for name in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH"):
        env.pop(name, None)
    venv_bin = str(Path(sys.executable).parent)
    env["PATH"] = ":".join(p for p in env.get("PATH", "/usr/bin:/bin").split(":") if p and p != venv_bin)
    env["PYTHONUNBUFFERED"] = "1"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"]
    return env


@pytest.fixture(scope="session")
def ros_workspace(ros_setup, tmp_path_factory) -> Path:
    """twor_sim colcon-built over the ROS install (once per session, in a temporary
    workspace), its runtime requirements checked importable there. Returns the workspace's
    ``install`` directory: ``source <ros_setup>; source <install>/local_setup.bash`` gives
    ``ros2 run twor_sim ...`` / ``ros2 launch twor_sim ...``."""
    import shutil
    import subprocess

    ws = tmp_path_factory.mktemp("real_ros_ws")
    shutil.copytree(REPO, ws / "src" / "twor_sim",
                    ignore=lambda d, names: [n for n in names if n in _NOT_SOURCE or n.endswith(".egg-info")])
    script = (f'source "{ros_setup}" && command -v colcon >/dev/null '
              '|| { echo "colcon is not installed in this ROS install" >&2; exit 3; } && '
              'python3 -c "import rclpy, yaml, numpy, viser, matplotlib" '
              '|| { echo "twor_sim needs requirements.txt in this ROS install\'s python '
              '(pip install -r requirements.txt)" >&2; exit 3; } && '
              'colcon --log-base log build --packages-select twor_sim --base-paths src '
              '--build-base build --install-base install')
    proc = subprocess.run(["bash", "-c", script], cwd=ws, env=ros_shell_env(), capture_output=True,
                          text=True, timeout=300)
    if proc.returncode == 3:
        _no_ros(proc.stderr.strip().splitlines()[-1])
    if proc.returncode != 0:
        pytest.fail(f"colcon build over {ros_setup} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return ws / "install"


@pytest.fixture
def ros_shell(ros_setup, ros_workspace, tmp_path):
    """A :class:`real_ros_kit.RosShell` (test/real_ros): a user's shell with the ROS install
    and twor_sim's workspace sourced, on a ROS domain of its own; every process it started
    is killed (by process group) after the test."""
    kit = str(Path(__file__).resolve().parent / "real_ros")
    if kit not in sys.path:
        sys.path.insert(0, kit)
    from real_ros_kit import RosShell

    shell = RosShell(ros_setup, ros_workspace, tmp_path)
    try:
        yield shell
    finally:
        shell.close()
