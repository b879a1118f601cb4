"""The fleet on the page without ROS: which namespaces hold an arm (from names as the ROS
graph gives them) and the grid of small arms (a real viser server, read back from the
handles)."""

import cmath

import pytest

from twor_sim.model.dynamics import ArmParams
from twor_sim.view.fleet import SMALL_SCALE, STATUS_COLOURS, find_arms, grid_cells

P = ArmParams(1.0, 2.0, 1.0, 0.5, g=9.81)


def test_an_arm_is_a_joint_states_topic_beside_a_simulator_below_the_viewer():
    topics = ["/joint_states", "/lab/arm1/joint_states", "/lab/arm0/joint_states", "/other/joint_states",
              "/lab/arm0/simulator/true_joint_states", "/lab/arm2/joint_states"]
    nodes = [("simulator", "/"), ("simulator", "/lab/arm0"), ("simulator", "/lab/arm1"),
             ("simulator", "/other"), ("gravity_compensation", "/lab/arm2")]  # arm2: no simulator
    assert find_arms(topics, nodes) == ["/", "/lab/arm0", "/lab/arm1", "/other"]
    assert find_arms(topics, nodes, under="/lab") == ["/lab/arm0", "/lab/arm1"]
    assert find_arms(topics, nodes, under="/lab/arm1") == ["/lab/arm1"]
    assert find_arms(topics, nodes, under="/la") == []  # a namespace, not a prefix of its name


def test_the_grid_covers_its_square_without_overlap():
    for n in (1, 2, 3, 5, 16, 17, 64):
        centres, side = grid_cells(n, 2.0)
        assert len(set(centres)) == n
        for x, y in centres:
            assert 2.4 + side / 2 - 1e-9 <= x <= 6.4 - side / 2 + 1e-9
            assert -2.0 + side / 2 - 1e-9 <= y <= 2.0 - side / 2 + 1e-9


@pytest.fixture
def server():
    pytest.importorskip("viser")
    from twor_sim.view import server as serving

    s = serving.serve("127.0.0.1", 0)
    yield s
    serving.stop(s)


def test_each_small_arm_is_drawn_at_its_cell_by_the_closed_form(server):
    """In its cell's frame (at the cell's centre) the masses are at z = s·L1 e^{iθ1} and
    + s·L2 e^{i(θ1+θ2)}, s = SMALL_SCALE · side / reach; the status colours by level."""
    from twor_sim.view.fleet import FleetGrid

    grid = FleetGrid(server, P, select=lambda ns: None, enqueue=lambda a: a())
    arms = ["/arm0", "/arm1", "/arm2"]
    grid.set_arms(arms)
    centres, side = grid_cells(3, P.l1 + P.l2)
    s = SMALL_SCALE * side / (P.l1 + P.l2)
    assert grid.dropdown.options == tuple(arms) and [grid.cells[a] for a in arms] == centres
    for k, (ns, q) in enumerate(zip(arms, ((0.6, 0.9), (-1.0, 2.0), (3.0, -0.5)))):
        grid.draw(ns, q)
        elbow = s * P.l1 * cmath.exp(1j * q[0])
        tip = elbow + s * P.l2 * cmath.exp(1j * (q[0] + q[1]))
        for handle, z in zip(grid.arms[ns].masses, (elbow, tip)):
            assert handle.name.startswith(f"/fleet/cell{k}/")
            assert handle.position.tolist() == pytest.approx([z.real, z.imag, 0.0], abs=1e-12)
    grid.set_status("/arm1", 2)
    assert tuple(grid.status["/arm1"].color) == STATUS_COLOURS[2]
    grid.set_arms(arms + ["/arm3"])  # an arm appearing later: laid out again, poses kept
    assert list(grid.arms) == arms + ["/arm3"] and grid.arms["/arm1"].pose == (-1.0, 2.0)
