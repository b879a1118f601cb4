"""The browser view's ROS-free core (twor_sim.view.history): configuration, history, status line."""

import math

import pytest

from twor_sim.defaults import VIEWER_PORT
from twor_sim.model.dynamics import ArmParams
from twor_sim.validation import InvalidValue
from twor_sim.view.history import RunHistory, ViewerConfig, find_simulator_status, status_line

P = ArmParams(1.0, 2.0, 0.5, 1.5, g=9.81)


def test_config_refuses_bad_values_naming_them():
    ok = ViewerConfig(params=P, joint_names=("a", "b"))
    assert (ok.host, ok.port, ok.history, ok.reach) == ("127.0.0.1", VIEWER_PORT, 10.0, 2.0)
    for field, value in (("port", -1), ("port", 65536), ("port", True), ("port", 80.0), ("history", 0.0),
                         ("history", math.inf), ("host", " "), ("simulator_node_name", ""),
                         ("controller_node_name", None)):
        with pytest.raises(InvalidValue) as e:
            ViewerConfig(params=P, joint_names=("a", "b"), **{field: value})
        assert e.value.field == field


def test_history_energy_is_the_models_and_the_window_slides():
    h = RunHistory(1.0, P)
    for k in range(31):  # 0 .. 3 s every 0.1 s, arriving at half speed of wall time
        h.append(0.1 * k, (0.3, -0.5), (1.0, -2.0), (0.0, 0.0), wall=0.2 * k)
    assert h.times()[0] == pytest.approx(2.0) and len(h) == 11
    # E = T + V by hand: T = ½ θ̇ᵀMθ̇, V = g[(m1+m2) L1 sin θ1 + m2 L2 sin(θ1+θ2)]
    m11 = 1.0 * 0.25 + 2.0 * (0.25 + 2.25 + 2 * 0.75 * math.cos(-0.5))
    m12 = 2.0 * (2.25 + 0.75 * math.cos(-0.5))
    m22 = 2.0 * 2.25
    t = 0.5 * (m11 * 1.0 + 2 * m12 * 1.0 * -2.0 + m22 * 4.0)
    v = 9.81 * (3.0 * 0.5 * math.sin(0.3) + 2.0 * 1.5 * math.sin(-0.2))
    assert h.energy() == pytest.approx([t + v] * 11, rel=1e-12)
    assert h.real_time_factor() == pytest.approx(0.5)
    tip = h.tip_trace((0.5, 1.5))[-1]
    assert tip == pytest.approx([0.5 * math.cos(0.3) + 1.5 * math.cos(-0.2),
                                 0.5 * math.sin(0.3) + 1.5 * math.sin(-0.2)])
    h.window = 0.35  # shrinking keeps the newest samples
    assert h.times().tolist() == pytest.approx([2.7, 2.8, 2.9, 3.0])


def test_real_time_factor_waits_for_half_a_wall_second():
    h = RunHistory(10.0, P)
    h.append(0.0, (0, 0), (0, 0), (0, 0), wall=5.0)
    h.append(0.4, (0, 0), (0, 0), (0, 0), wall=5.4)
    assert h.real_time_factor() is None


def test_simulator_status_is_found_by_name_in_any_namespace():
    statuses = [("gravity_compensation", "ok", []), ("/arm1/simulator", "held", [("k", "v")])]
    assert find_simulator_status(statuses, "/arm1/simulator")[1] == "held"
    assert find_simulator_status(statuses, "simulator")[1] == "held"
    assert find_simulator_status(statuses, "other_sim") is None


def test_status_line_lists_what_is_known():
    assert status_line(2.0, None) == "t = 2.00 s"
    assert status_line(2.0, 0.5, ("simulator", "", [("dropped", "0 s")])) == \
        "t = 2.00 s · real-time factor 0.50 · dropped: 0 s"


def test_status_table_has_one_row_per_fact():
    from twor_sim.view.history import status_table

    diag = ("simulator", "paused", [("command status", "held"), ("fault", "non-finite state"),
                                    ("total energy (J)", "3.8")])
    rows = status_table(2.0, 0.5, diag).splitlines()[2:]
    assert rows == ["| state | paused |", "| simulated time | 2.00 s |", "| real-time factor | 0.50 |",
                    "| command | held |", "| fault | non-finite state |"]
    waiting = status_table(None, None, note="no /diagnostics").splitlines()[2:]
    assert waiting[0] == "| state | waiting for joint_states · no /diagnostics |"
    assert all(r.endswith("| — |") for r in waiting[1:])
