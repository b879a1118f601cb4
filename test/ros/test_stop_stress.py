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
The driver is :func:`bench.stops.run_stops` (also the 1,000-stop benchmark).

Run alone: ``pytest -m stop_stress``. ``TWOR_SIM_STOPS`` (default 150) sets the number of
stops, ``TWOR_SIM_STOP_SEED`` replays a run (the seed is printed, and named on failure).
"""

from __future__ import annotations

import os
import random

import pytest

from bench.stops import cpu_hog, run_stops
from conftest import installed_env

pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.stop_stress]

STOPS = int(os.environ.get("TWOR_SIM_STOPS", "150"))
WORKERS = 3  # stops at a time (each in namespaces of its own)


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
    detail = "\n".join(f"{s.line()}\n{s.tail[-1200:]}" for s in bad[:3])
    assert not bad, (f"{len(bad)} of {len(report.stops)} stops were not clean (TWOR_SIM_STOP_SEED={seed}):\n"
                     f"{report.summary()}\n{detail}")
