"""twor_sim.ros.process.runtime's stop order with stand-in nodes (no ROS graph): every registered
``ask`` runs before the first registered ``stop`` (so a fleet's threads wind down
together), then the stops node by node, then the executors, the nodes last first, the
context; and :func:`warm_up` leaves the imported message types' type support loaded."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


class StandIn:
    def __init__(self, name: str, log: list) -> None:
        self.name, self.log = name, log

    def get_fully_qualified_name(self) -> str:
        return f"/{self.name}"

    def destroy_node(self) -> None:
        self.log.append(("destroy", self.name))


class Context:
    def __init__(self, log: list) -> None:
        self.log = log

    def try_shutdown(self) -> None:
        self.log.append(("shutdown",))


class Executor:
    def __init__(self, log: list) -> None:
        self.log = log

    def shutdown(self) -> None:
        self.log.append(("executor",))


def test_every_ask_runs_before_the_first_stop_then_the_order_of_close():
    from twor_sim.ros.process.runtime import close, register_stop

    log: list = []
    nodes = [StandIn(n, log) for n in ("a", "b", "c")]
    for node in nodes:
        register_stop(node, lambda n=node.name: log.append(("stop", n)),
                      ask=lambda n=node.name: log.append(("ask", n)))
    register_stop(nodes[1], lambda: log.append(("stop", "b2")))  # (no ask: only its stop)
    assert close(nodes, [Executor(log)], Context(log)) == []
    assert log[:3] == [("ask", "a"), ("ask", "b"), ("ask", "c")]
    rest = [e for e in log[3:] if e[0] != "ask"]  # (stop_threads asks again: idempotent asks)
    assert rest == [("stop", "a"), ("stop", "b"), ("stop", "b2"), ("stop", "c"), ("executor",),
                    ("destroy", "c"), ("destroy", "b"), ("destroy", "a"), ("shutdown",)]


def test_warm_up_loads_the_type_support_of_the_imported_message_types():
    from sensor_msgs.msg import Illuminance  # (a type nothing of twor_sim uses)

    from twor_sim.ros.process.runtime import warm_up

    warm_up()
    assert type(Illuminance)._TYPE_SUPPORT is not None


def test_the_viewer_imports_viser_before_it_starts_ros(monkeypatch):
    """viser's import is most of the viewer's start-up (seconds under a CPU hog): done in
    the node's constructor, a signal during it waited for it (the 1,000-stop bench's one
    bad stop); done before ROS starts, a signal then ends the console script at once."""
    from twor_sim.ros import viewer_node

    calls = []
    monkeypatch.setattr(viewer_node.serving, "import_viser", lambda: calls.append("import viser"))
    monkeypatch.setattr(viewer_node, "run_node", lambda *a: calls.append("run_node"))
    viewer_node.main([])
    assert calls == ["import viser", "run_node"]


def test_a_viewer_without_viser_still_starts_and_says_why(monkeypatch):
    from twor_sim.ros import viewer_node
    from twor_sim.view.server import ServeError

    def missing():
        raise ServeError("the viewer needs the viser package")

    calls = []
    monkeypatch.setattr(viewer_node.serving, "import_viser", missing)
    monkeypatch.setattr(viewer_node, "run_node", lambda *a: calls.append("run_node"))
    viewer_node.main([])
    assert calls == ["run_node"]  # (the node's constructor refuses with the reason, status 2)


def test_the_fleet_imports_its_nodes_modules_before_it_starts_ros():
    """As the viewer's viser: the hosted nodes' modules are imported before ROS starts (a
    fresh interpreter: in this one they are imported already)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from twor_sim.ros import fleet_node\n"
            "from twor_sim.ros.process import runtime\n"
            "runtime.run_nodes = lambda *a, **k: print(sorted(m for m in sys.modules if m.endswith('_node')"
            " and m.startswith('twor_sim.ros.')))\n"
            "fleet_node.main([])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for module in ("simulator_node", "gravity_compensation_node", "computed_torque_node"):
        assert f"twor_sim.ros.{module}" in out.stdout, out.stdout


def test_the_executor_is_chosen_by_name_or_by_twor_sim_executor(monkeypatch):
    from twor_sim.ros.process.runtime import EXECUTOR_ENV, executor_name

    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_name() == "single"
    monkeypatch.setenv(EXECUTOR_ENV, " Events ")
    assert executor_name() == "events" and executor_name("single") == "single"
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(ValueError, match=r"TWOR_SIM_EXECUTOR='multi': choose one of single, events"):
        executor_name()


def test_an_executable_given_an_unknown_executor_refuses_to_start_in_one_line():
    import os
    import subprocess
    import sys

    from conftest import REPO, refusal

    env = {**os.environ, "TWOR_SIM_EXECUTOR": "multi"}
    proc = subprocess.Popen([sys.executable, "-m", "twor_sim.ros.gravity_compensation_node"], cwd=REPO,
                            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    reason = refusal(proc, "gravity_compensation", 60.0)
    assert reason == "TWOR_SIM_EXECUTOR='multi': choose one of single, events"
