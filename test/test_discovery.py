"""The discovery profile (twor_sim.discovery, config/fastdds_discovery.xml; docs/networking.md
"The late match"): a participant the project starts announces itself every 0.5 s (measured on
the wire: its announcements counted at a port of the domain's, on loopback), never over a
profile the user named, and every starter uses the one function."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import REPO, installed_env
from twor_sim import discovery
from twor_sim.testing.domain import claim_domain_id

PROFILE = REPO / "config" / "fastdds_discovery.xml"
NS = "{http://www.eprosima.com}"
#: A profile file with no profile in it: Fast DDS's defaults.
EMPTY = '<?xml version="1.0"?><dds xmlns="http://www.eprosima.com"><profiles/></dds>\n'


def test_a_profile_the_user_named_always_wins():
    for name in discovery.PROFILE_VARIABLES:
        env = {name: "/home/me/mine.xml", "OTHER": "1"}
        assert discovery.discovery_env(env) == {}
        assert discovery.apply(env) == {} and env == {name: "/home/me/mine.xml", "OTHER": "1"}
    ours = {"FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE)}
    env = {"FASTDDS_DEFAULT_PROFILES_FILE": ""}  # set but empty: nothing named
    assert discovery.apply(env) == ours and env == ours
    assert discovery.discovery_env({}) == ours


@pytest.mark.parametrize("name", discovery.USER_CHOICES)
def test_xml_qos_or_a_skipped_default_file_is_the_users_choice_too(name, tmp_path):
    """RMW_FASTRTPS_USE_QOS_FROM_XML=1 (rmw takes the QoS from the user's XML) or
    SKIP_DEFAULT_XML_FILE=1 (no default XML wanted): nothing added."""
    env = {name: "1"}
    assert discovery.user_profile(env, tmp_path) == name
    assert discovery.apply(env, tmp_path) == {} and env == {name: "1"}
    assert discovery.discovery_env({name: ""}, tmp_path) == {"FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE)}


@pytest.mark.parametrize("name", discovery.DEFAULT_FILES)
def test_a_default_profile_file_in_the_working_directory_is_the_users_choice(name, tmp_path):
    """Fast DDS loads DEFAULT_FASTDDS_PROFILES.xml (or the older name) from the working
    directory: a user's file there is kept, ours not added over it."""
    assert discovery.discovery_env({}, tmp_path) == {"FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE)}
    (tmp_path / name).write_text(EMPTY)
    assert discovery.user_profile({}, tmp_path) == name
    assert discovery.discovery_env({}, tmp_path) == {}


def test_the_profile_sets_only_the_announcement_period_of_the_default_participant():
    root = ET.parse(PROFILE).getroot()
    (participant,) = root.iter(NS + "participant")
    assert participant.get("is_default_profile") == "true"
    leaves = [(e.tag.replace(NS, ""), (e.text or "").strip()) for e in participant.iter() if len(e) == 0]
    assert leaves == [("sec", "0"), ("nanosec", "500000000")]  # only the period: no transport, no peers
    assert [e.tag.replace(NS, "") for e in participant.iter()] == [
        "participant", "rtps", "builtin", "discovery_config", "leaseAnnouncement", "sec", "nanosec"]


def test_the_tests_and_the_bench_run_with_it():
    """conftest applied it for this session (unless the caller named a profile), and the bench's
    processes get it."""
    import conftest
    from bench.procs import ros_env

    if not conftest.DISCOVERY_ADDED:  # the caller named a profile: kept
        assert any(os.environ.get(name) for name in discovery.PROFILE_VARIABLES)
        assert all(ros_env().get(name) == os.environ.get(name) for name in discovery.PROFILE_VARIABLES)
        return
    assert conftest.DISCOVERY_ADDED == {"FASTDDS_DEFAULT_PROFILES_FILE": str(PROFILE)}
    assert os.environ["FASTDDS_DEFAULT_PROFILES_FILE"] == str(PROFILE)
    assert ros_env()["FASTDDS_DEFAULT_PROFILES_FILE"] == str(PROFILE)


@pytest.mark.parametrize("launch_file", ["twor_sim.launch.py", "twor_sim_ros2_control.launch.py"])
@pytest.mark.parametrize("user", [None, "FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE"])
def test_the_launch_files_set_it_for_their_nodes_unless_the_user_named_one(monkeypatch, launch_file, user):
    import importlib.util

    sys.path.insert(0, str(REPO / "test" / "ros"))
    from launch_stand_ins import stand_ins

    for name, mod in stand_ins(str(REPO)).items():
        monkeypatch.setitem(sys.modules, name, mod)
    for name in discovery.PROFILE_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    if user:
        monkeypatch.setenv(user, "/home/me/mine.xml")
    spec = importlib.util.spec_from_file_location("launch_under_test", REPO / "launch" / launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (entities,) = module.generate_launch_description().args
    env = [e.args for e in entities if type(e).__name__ == "SetEnvironmentVariable"]
    assert env == ([] if user else [("FASTDDS_DEFAULT_PROFILES_FILE", str(PROFILE))])


#: A plain rclpy participant.
ANNOUNCER = [sys.executable, "-c", "import rclpy, time; rclpy.init(); node = rclpy.create_node('announcer'); "
             "time.sleep(60)"]


def _announcements(env: dict, seconds: float, cmd=ANNOUNCER) -> list[float]:
    """Arrival times (s after start) of the SPDP announcements of the one participant of the
    process ``cmd`` (default: a plain rclpy node) started with ``env``, alone on a domain of its
    own, at participant 3's metatraffic port (LOCALHOST: Fast DDS announces to participants 0..3
    of the domain on 127.0.0.1; this one is participant 0)."""
    with claim_domain_id() as claim:
        port = 7400 + 250 * claim.id + 10 + 2 * 3
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", port))
            s.settimeout(0.1)
            env = {**env, "ROS_DOMAIN_ID": str(claim.id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
            proc = subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.DEVNULL)
            try:
                # ``seconds`` from its first announcement (however long its start-up takes; 120 s at most)
                t0, got = time.monotonic(), []
                while time.monotonic() - (got[0] if got else t0 + 120.0 - seconds) < seconds:
                    try:
                        data, _ = s.recvfrom(65535)
                    except TimeoutError:
                        assert proc.poll() is None, "the participant's process ended"
                        continue
                    if data[:4] == b"RTPS" and b"\x00\x01\x00\xc2" in data:  # from the SPDP writer
                        got.append(time.monotonic())
                assert got, "no announcement within 120 s"
                return [t - t0 for t in got]
            finally:
                proc.kill()
                proc.wait(timeout=20)


def _periods(times: list[float]) -> list[float]:
    """The intervals after the initial burst (5 announcements 0.1 s apart)."""
    return [b - a for a, b in zip(times[5:], times[6:])]


def test_a_participant_started_with_the_project_environment_announces_every_half_second():
    env = {k: v for k, v in os.environ.items() if k not in discovery.PROFILE_VARIABLES}
    discovery.apply(env)
    times = _announcements(env, 6.0)
    periods = _periods(times)
    assert len(periods) >= 4, times  # (3 s apart, Fast DDS's default, there would be at most 1)
    assert all(0.3 < p < 0.9 for p in periods), periods


def test_the_installed_package_finds_its_installed_profile(colcon_install):
    share = colcon_install / "share" / "twor_sim" / "config" / "fastdds_discovery.xml"
    assert share.read_bytes() == PROFILE.read_bytes()
    env = installed_env(colcon_install)
    for name in discovery.PROFILE_VARIABLES:
        env.pop(name, None)
    code = "from twor_sim import discovery; print(discovery.discovery_env())"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd="/", capture_output=True, text=True,
                         timeout=60, check=True).stdout
    assert out.strip() == repr({"FASTDDS_DEFAULT_PROFILES_FILE": str(share)})
    assert Path(discovery.__file__).resolve().is_relative_to(REPO)  # (this session's copy: the source tree's)


def _without_a_profile() -> dict:
    return {k: v for k, v in os.environ.items() if k not in discovery.PROFILE_VARIABLES}


def test_the_demo_announces_every_half_second_and_not_over_a_users_profile(tmp_path):
    """``make run``'s process (python -m twor_sim.ros.demo) sets the profile for itself; a profile
    the user named (here an empty one: Fast DDS's defaults) is kept."""
    demo = [sys.executable, "-m", "twor_sim.ros.demo", "--no-viewer", "--duration", "180"]
    env = {**_without_a_profile(), "PYTHONPATH": str(REPO)}
    periods = _periods(_announcements(env, 8.0, demo))
    assert len(periods) >= 4 and all(0.3 < p < 0.9 for p in periods), periods
    mine = tmp_path / "mine.xml"
    mine.write_text('<?xml version="1.0"?><dds xmlns="http://www.eprosima.com"><profiles/></dds>\n')
    periods = _periods(_announcements({**env, "FASTDDS_DEFAULT_PROFILES_FILE": str(mine)}, 8.0, demo))
    assert periods and all(p > 2.5 for p in periods), periods  # Fast DDS's 3 s


def test_an_executable_started_by_hand_announces_every_half_second_and_not_over_a_users_choice(
        colcon_install, tmp_path):
    """``ros2 run twor_sim simulator_node`` typed in a shell that names no profile: the
    executable sets the profile for itself before its participant; a profile the user named
    (an empty one: Fast DDS's defaults) is kept."""
    cmd = [str(colcon_install / "lib" / "twor_sim" / "simulator_node")]
    env = {k: v for k, v in installed_env(colcon_install).items() if k not in discovery.PROFILE_VARIABLES}
    periods = _periods(_announcements(env, 6.0, cmd))
    assert len(periods) >= 4 and all(0.3 < p < 0.9 for p in periods), periods
    mine = tmp_path / "mine.xml"
    mine.write_text(EMPTY)
    periods = _periods(_announcements({**env, "FASTDDS_DEFAULT_PROFILES_FILE": str(mine)}, 7.0, cmd))
    assert periods and all(p > 2.5 for p in periods), periods  # Fast DDS's 3 s


def test_the_kits_context_sets_the_profile_for_its_process_unless_one_is_named():
    code = ("import os; from twor_sim.testing.domain import isolated_context, claim_domain_id; "
            "c = claim_domain_id(); ctx = isolated_context(c.id); "
            "print(os.environ.get('FASTDDS_DEFAULT_PROFILES_FILE')); ctx.try_shutdown()")
    env = {**_without_a_profile(), "PYTHONPATH": str(REPO)}
    run = lambda env: subprocess.run([sys.executable, "-c", code], env=env, cwd="/", capture_output=True,  # noqa: E731
                                     text=True, timeout=60, check=True).stdout.strip()
    assert run(env) == str(PROFILE)
    assert run({**env, "FASTRTPS_DEFAULT_PROFILES_FILE": "/x.xml"}) == "None"
