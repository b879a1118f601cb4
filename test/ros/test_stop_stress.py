"""Stopping never crashes, under any load: stops by the hundred.

The installed executables (a real ``colcon build``) started and stopped at seeded random
moments under a CPU hog on both cores (two busy-loop processes, killed in a finalizer):
the simulator at its defaults, as fast as possible with ``/clock``, in lockstep waiting
with no controller, in lockstep with a controller answering; both controllers while a
simulator feeds them; the viewer with a page open. Signals from 0.1 s after exec
(during the start-up imports, before the first sample) to 3 s, or 0–1.5 s after the node
is up; SIGINT, SIGTERM, or two of them 0–50 ms apart. Every stop must be clean: gone
within 5 s of the first signal, status 0, nothing on its output a user would read as a
crash (:data:`bench.stops.CRASH_WORDS`).
The driver is :func:`bench.stops.run_stops` (also the 1,000-stop benchmark). The same in
one process: testing-kit arms opened and closed by the hundred while a controller publishes.

Run alone: ``pytest -m stop_stress``. ``TWOR_SIM_STOPS`` (default 150) sets the number of
stops, ``TWOR_SIM_STOP_SEED`` replays a run (the seed is printed, and named on failure).
"""

from __future__ import annotations

import os
import random

import pytest

from bench.stops import FLEET_16, cpu_hog, run_stops
from conftest import installed_env

#: Bounded, beyond the suite's 300 s per test: a couple of minutes each on a 2-core machine
#: with only the hog, over ten on one that other jobs load as much again.
pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.stop_stress, pytest.mark.timeout(1200)]

STOPS = int(os.environ.get("TWOR_SIM_STOPS", "150"))
WORKERS = 3  # stops at a time (each in namespaces of its own; 5 made the load itself the failure)


@pytest.fixture
def hog():
    """Both cores busy for the test (killed in the finalizer, by pid)."""
    with cpu_hog(2) as h:
        yield h


@pytest.fixture
def seed():
    value = int(os.environ.get("TWOR_SIM_STOP_SEED") or random.SystemRandom().randrange(1 << 30))
    print(f"stop-stress seed {value} (replay: TWOR_SIM_STOP_SEED={value})")
    return value


def test_installed_executables_stop_cleanly_at_any_moment_under_a_cpu_hog(colcon_install, tmp_path, hog,
                                                                           seed):
    report = run_stops(colcon_install / "lib" / "twor_sim", installed_env(colcon_install), STOPS, seed,
                       tmp_path / "logs", WORKERS)
    print(report.summary())
    assert len(report.stops) >= STOPS
    bad = report.bad
    detail = "\n".join([*(s.line() for s in bad), *(f"{s.line()}:\n{s.tail[-1200:]}" for s in bad[:3])])
    assert not bad, (f"{len(bad)} of {len(report.stops)} stops were not clean (TWOR_SIM_STOP_SEED={seed}):\n"
                     f"{report.summary()}\n{detail}")


FLEET_STOPS = int(os.environ.get("TWOR_SIM_FLEET_STOPS", "4"))


def test_a_fleet_of_16_arms_stops_within_the_limit_on_one_signal_under_a_cpu_hog(colcon_install, tmp_path,
                                                                                hog, seed):
    """``fleet_node`` with 16 arms (32 nodes and the fleet in one process: ``ros2 launch``'s
    grace for all of them is 5 s), one at a time, stopped at seeded random moments while
    it is being built or running: every stop clean within the same limit."""
    report = run_stops(colcon_install / "lib" / "twor_sim", installed_env(colcon_install), FLEET_STOPS, seed,
                       tmp_path / "logs", workers=1, scenarios=(FLEET_16,))
    print(report.summary())
    bad = report.bad
    assert len(report.stops) == FLEET_STOPS
    assert not bad, (f"{len(bad)} of {len(report.stops)} fleet stops not clean (TWOR_SIM_STOP_SEED={seed}):\n"
                     + "\n".join(f"{s.line()}:\n{s.tail[-1500:]}" for s in bad))


KIT_ARMS = int(os.environ.get("TWOR_SIM_KIT_ARMS", "100"))


def test_testing_kit_arms_open_and_close_by_the_hundred_while_a_controller_publishes(hog, seed):
    """In one process, under the hog: arms opened and closed, each while a controller
    publishes (in lockstep the gravity-compensation node answering; without, a 500 Hz
    timer publishing commands), closed after a seeded random run (0 to 50 ms of simulated
    time, 0: at once). Every close returns, and no thread of an arm is left behind."""
    import threading

    from std_msgs.msg import Float64MultiArray

    from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
    from twor_sim.testing import simulated_arm

    rng = random.Random(seed)
    for k in range(KIT_ARMS):
        lockstep = k % 2 == 0
        with simulated_arm(lockstep=lockstep, initial_positions=[0.3, -0.5]) as arm:
            if lockstep:
                arm.add_node(GravityCompensationNode(context=arm.context))
            else:
                pub = arm.node.create_publisher(Float64MultiArray, "effort_commands", 10)
                arm.node.create_timer(0.002, lambda pub=pub: pub.publish(Float64MultiArray(data=[0.1, 0.0])))
            arm.run(rng.choice([0.0, 0.01, 0.05]))
    left = [t.name for t in threading.enumerate() if t.name in ("twor_sim_physics", "twor_sim_arm_executor")]
    assert not left, f"threads left behind after {KIT_ARMS} arms (TWOR_SIM_STOP_SEED={seed}): {left}"
