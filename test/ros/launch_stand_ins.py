"""The launch files loaded without ROS ``launch``: what test_launch.py and
test_ros2_control_launch.py check them through.

ROS ``launch`` / ``launch_ros`` are not on PyPI, so a launch file is loaded with stand-ins
for them that record what it builds (the argument declarations, the OpaqueFunction, each
Node's keyword arguments), and the OpaqueFunction is run on a context holding the
arguments' values, as ``ros2 launch`` does after applying the declared defaults.
"""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from conftest import REPO


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


def stand_ins(share: str) -> dict:
    """The modules a launch file imports, by name, as stand-ins that record; ``share`` is
    the twor_sim package's share directory (any other package asked for fails the test)."""
    mods = {name: types.ModuleType(name) for name in
            ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
             "ament_index_python", "ament_index_python.packages")}
    mods["launch"].LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    mods["launch"].Event = type("Event", (), {})
    mods["launch"].EventHandler = type("EventHandler", (_Recorded,), {})
    for action in ("DeclareLaunchArgument", "OpaqueFunction", "OpaqueCoroutine", "RegisterEventHandler",
                   "SetEnvironmentVariable"):
        setattr(mods["launch.actions"], action, type(action, (_Recorded,), {}))
    mods["launch.substitutions"].LaunchConfiguration = _LaunchConfiguration
    mods["launch_ros.actions"].Node = type("Node", (_Recorded,), {})
    mods["ament_index_python.packages"].get_package_share_directory = \
        lambda pkg: share if pkg == "twor_sim" else pytest.fail(f"asked for package {pkg}")
    return mods


def describe(monkeypatch, launch_file: Path, share: str) -> tuple[dict, object]:
    """(declared arguments by name, ``nodes(**values)``): ``launch_file``'s description built
    with the stand-ins (installed in ``sys.modules`` through ``monkeypatch``), and its node
    list (each Node's keyword arguments, those started by an event handler in its place, with
    ``"on_event": <the handler's matcher>`` added) for launch arguments ``values``, the rest
    at their declared defaults. The OpaqueFunction must come after every declaration."""
    for name, mod in stand_ins(share).items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location(f"{launch_file.stem.replace('.', '_')}_under_test",
                                                  launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    (entities,) = module.generate_launch_description().args
    declared = {e.args[0]: e.kwargs for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    assert entities[-1] is opaque  # after every declaration: the values are known when it runs

    def nodes(**values):
        unknown = set(values) - set(declared)
        assert not unknown, f"not declared: {unknown}"
        context = {name: kw["default_value"] for name, kw in declared.items()} | values
        got = []
        for entity in opaque.kwargs["function"](context):
            kind = type(entity).__name__
            if kind == "Node":
                got.append(entity.kwargs)
            elif kind == "RegisterEventHandler":
                (handler,) = entity.args
                matcher = handler.kwargs["matcher"]
                got += [n.kwargs | {"on_event": matcher} for n in handler.kwargs["entities"]]
        return got

    return declared, nodes


def declared_and_read(monkeypatch, launch_file: Path) -> tuple[list, list]:
    """(what ``launch_file`` declares when run, the records of twor_sim/launch_args.py that
    docs/' table is rendered from, tools/launch_tables.py), each a list of (name, default,
    description, choices or None): the file run with the stand-ins and the share directory the
    tables write."""
    from tools import launch_tables
    from twor_sim.launch_args import SHARE

    declared, _ = describe(monkeypatch, launch_file, SHARE)
    run = [(name, kw.get("default_value"), kw.get("description"),
            tuple(kw["choices"]) if "choices" in kw else None) for name, kw in declared.items()]
    read = list(launch_tables.arguments(str(launch_file.relative_to(REPO))))
    return run, read
