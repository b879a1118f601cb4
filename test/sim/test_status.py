"""twor_sim.sim.status: the simulator's /diagnostics status, without ROS (docs/interface.md,
"Diagnostics"): level and message for each state, the key/values, when to report."""

from __future__ import annotations

import math

import pytest

from oracles import closed_form_accel, rk4_reference
from twor_sim.model.dynamics import ArmParams
from twor_sim.sim.simulation import SimConfig, Simulator, StateDiverged
from twor_sim.sim.status import (
    ERROR,
    FELL_BEHIND_NS,
    OK,
    WAIT_WARN_S,
    WARN,
    Counters,
    RateMeter,
    StatusMonitor,
    command_status_log,
    plan_warnings,
    simulator_status,
)
from twor_sim.sim.time_modes import Plan, Timing
from twor_sim.stamps import NS_PER_SEC

P = ArmParams(1.0, 2.0, 0.5, 0.7, g=9.81)
X0 = (0.3, -0.5)


def sim_of(**cfg) -> Simulator:
    return Simulator(SimConfig(params=P, initial_positions=X0, **cfg))


def diverged() -> Simulator:
    sim = sim_of(effort_limits=(math.inf, math.inf), command_timeout=0.0)
    sim.set_command((1e300, 0.0))
    with pytest.raises(StateDiverged):
        sim.step(5)
    return sim


def timed_out() -> Simulator:
    sim = sim_of(command_timeout=0.1)
    sim.set_command((1.0, 1.0))
    sim.step(200)
    return sim


def held() -> Simulator:
    return sim_of(wait_for_command=True)


CASES = [
    ("running", sim_of, Counters(), OK, "running"),
    ("held", held, Counters(), OK, "held until the first command"),
    ("timed out", timed_out, Counters(), WARN, "no valid command for 0.1 s (simulated): zero torque"),
    ("fell behind", sim_of, Counters(fell_behind=True, dropped_s=0.4), WARN, "fell behind real time"),
    ("waiting", sim_of, Counters(lockstep=True, mode="wait", waiting_s=WAIT_WARN_S), WARN,
     "waiting for the controller"),
    ("sync waiting", sim_of, Counters(lockstep=True, mode="sync", waiting_s=3.0), WARN,
     "waiting for the controller"),
    ("lockstep healthy", sim_of, Counters(lockstep=True, mode="wait", waiting_s=0.001), OK, "running"),
    ("lockstep free", sim_of, Counters(lockstep=True, mode="free", lockstep_timeouts=1), WARN,
     "running without the controller (no answer within lockstep_timeout)"),
    ("paused", sim_of, Counters(paused=True), OK, "paused"),
    ("diverged", diverged, Counters(), ERROR, "non-finite state: paused until ~/reset"),
    # Precedence: a fault outranks everything, a pause the lockstep and pacing troubles.
    ("diverged+paused", diverged, Counters(paused=True, fell_behind=True), ERROR,
     "non-finite state: paused until ~/reset"),
    ("paused+waiting", sim_of, Counters(paused=True, lockstep=True, mode="wait", waiting_s=9.0), OK,
     "paused"),
    ("waiting+behind", sim_of, Counters(lockstep=True, mode="sync", waiting_s=1.0, fell_behind=True), WARN,
     "waiting for the controller"),
    ("behind+held", held, Counters(fell_behind=True), WARN, "fell behind real time"),
]


@pytest.mark.parametrize("make, counters, level, message", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_level_and_message_per_state(make, counters, level, message):
    s = simulator_status(make(), counters)
    assert (s.level, s.message) == (level, message)
    assert s.headline == (level, message)


def test_key_values_carry_time_rtf_command_lockstep_dropped_and_energy():
    sim = sim_of(command_timeout=0.0)
    sim.set_command((0.5, -0.25))
    sim.step(1234)
    c = Counters(lockstep=True, mode="go", lockstep_timeouts=3, dropped_s=0.25, achieved_rtf=0.98765,
                 real_time_factor=2.0)
    values = dict(simulator_status(sim, c).values)
    assert values["simulated time (s)"] == "1.234000"
    assert values["achieved real-time factor"] == "0.9877"
    assert values["target real-time factor"] == "2"
    assert values["command status"] == "active"
    assert values["applied effort (N*m)"] == "[0.5, -0.25]"
    assert values["lockstep"] == "go" and values["lockstep timeouts"] == "3"
    assert values["dropped simulated time (s)"] == "0.25"
    assert values["fault"] == ""
    # Total energy of the state reached, against the closed-form reference motion and the
    # energy written out from the textbook (Modern Robotics §8.1), not the code's own energy().
    x = rk4_reference(closed_form_accel(P.m1, P.m2, P.l1, P.l2, P.g), (*X0, 0.0, 0.0), 1e-3, 1234,
                      torque=(0.5, -0.25))[-1]
    q1, q2, v1, v2 = x
    m1, m2, l1, l2, g = P.m1, P.m2, P.l1, P.l2, P.g
    kinetic = 0.5 * m1 * l1**2 * v1**2 + 0.5 * m2 * ((l1**2 + 2 * l1 * l2 * math.cos(q2) + l2**2) * v1**2
                                                      + 2 * (l2**2 + l1 * l2 * math.cos(q2)) * v1 * v2
                                                      + l2**2 * v2**2)
    potential = g * ((m1 + m2) * l1 * math.sin(q1) + m2 * l2 * math.sin(q1 + q2))
    assert float(values["total energy (J)"]) == pytest.approx(kinetic + potential, abs=1e-7)


def test_free_running_and_fast_values():
    values = dict(simulator_status(sim_of(), Counters(real_time_factor=0.0)).values)
    assert values["lockstep"] == "off" and values["target real-time factor"] == "as fast as possible"
    assert values["achieved real-time factor"] == "n/a" and values["command status"] == "none"


def test_a_fault_is_reported_with_its_reason_and_finite_values():
    sim = diverged()
    values = dict(simulator_status(sim, Counters()).values)
    assert values["fault"] == sim.fault and "command [1e+300, 0]" in values["fault"]
    assert all(math.isfinite(float(values[k])) for k in ("simulated time (s)", "total energy (J)"))
    sim.reset()
    assert simulator_status(sim, Counters()).message == "running"


def test_rate_meter_measures_simulated_per_wall_time():
    m = RateMeter()
    assert m.read(5 * NS_PER_SEC, 0) is None
    assert m.read(6 * NS_PER_SEC, 2 * NS_PER_SEC) == 2.0
    assert m.read(6 * NS_PER_SEC, 3 * NS_PER_SEC) is None  # no wall time passed
    assert m.read(8 * NS_PER_SEC, 3 * NS_PER_SEC) == 0.0  # paused: no simulated time


class Mode:
    """A time mode as the node holds it (time_modes.FreeRunning / Lockstep): what is read."""

    def __init__(self, state="running", timeouts=0, waiting_since_ns=0):
        self.state, self.timeouts, self.waiting_since_ns = state, timeouts, waiting_since_ns


def test_monitor_sends_periodically_and_at_once_on_a_change_only():
    h, sim, timing = StatusMonitor(), sim_of(), Timing(1000.0)
    mode = Mode()
    assert h.check(0, sim, mode, timing, paused=False, periodic=True).message == "running"
    assert h.check(1, sim, mode, timing, paused=False) is None  # no change: nothing
    assert h.check(2, sim, mode, timing, paused=True).message == "paused"  # a change: at once
    assert h.check(3, sim, mode, timing, paused=True) is None
    assert h.check(NS_PER_SEC, sim, mode, timing, paused=True, periodic=True).message == "paused"  # periodic


def test_monitor_measures_the_achieved_rate_between_periodic_checks():
    h, sim, timing = StatusMonitor(), sim_of(), Timing(1000.0)
    h.check(0, sim, Mode(), timing, paused=False, periodic=True)
    sim.step(500)
    h.check(NS_PER_SEC // 2, sim, Mode(), timing, paused=True)  # a change in between: not a rate reading
    sim.step(500)
    s = h.check(2 * NS_PER_SEC, sim, Mode(), timing, paused=False, periodic=True)
    assert dict(s.values)["achieved real-time factor"] == "0.5"


def test_fell_behind_lasts_after_the_last_drop_and_counts_the_dropped_time():
    h, sim, timing = StatusMonitor(), sim_of(), Timing(1000.0)
    h.check(0, sim, Mode(), timing, paused=False, periodic=True)
    h.dropped(10, 0)  # nothing dropped: nothing said
    assert h.check(11, sim, Mode(), timing, paused=False) is None
    h.dropped(NS_PER_SEC, 250)
    s = h.check(NS_PER_SEC, sim, Mode(), timing, paused=False)
    assert (s.level, s.message) == (WARN, "fell behind real time")
    assert dict(s.values)["dropped simulated time (s)"] == "0.25"
    assert h.check(NS_PER_SEC + FELL_BEHIND_NS - 1, sim, Mode(), timing, paused=False) is None  # still
    s = h.check(NS_PER_SEC + FELL_BEHIND_NS, sim, Mode(), timing, paused=False)
    assert s.message == "running" and dict(s.values)["dropped simulated time (s)"] == "0.25"


def test_monitor_reads_the_lockstep_wait_from_the_mode():
    h, sim = StatusMonitor(), sim_of()
    lockstep = Timing(1000.0, lockstep=True)
    waiting = Mode("wait", timeouts=2, waiting_since_ns=NS_PER_SEC)
    s = h.check(NS_PER_SEC + int(WAIT_WARN_S * NS_PER_SEC) - 1, sim, waiting, lockstep, paused=False,
                periodic=True)
    assert s.message == "running" and dict(s.values)["lockstep timeouts"] == "2"
    s = h.check(NS_PER_SEC + int(WAIT_WARN_S * NS_PER_SEC), sim, waiting, lockstep, paused=False)
    assert (s.level, s.message) == (WARN, "waiting for the controller")
    # Free running (not lockstep): a mode's wait means nothing.
    assert h.check(10 * NS_PER_SEC, sim, waiting, Timing(1000.0), paused=False).message == "running"


def test_log_lines_for_command_status_changes_and_plans():
    assert command_status_log("none", "active", 0.5) is None
    assert command_status_log("timed_out", "active", 0.5) == ("info", "effort commands resumed")
    assert plan_warnings(Plan(), 1000.0, 1.0) == []
    assert plan_warnings(Plan(timed_out=True), 1000.0, 2.5) == [
        "lockstep: no answer from the controller for 2.5 s (wall); going on without waiting until commands "
        "come again"]
