"""twor_sim.testing: test your own controller against the simulated arm in plain pytest.

Usage, with the pytest plugin (fixture ``twor_arm``)::

    def test_holds(twor_arm):
        arm = twor_arm(initial_positions=[0.3, -0.5])
        arm.add_node(MyController(context=arm.context))
        arm.run(2.0)
        assert abs(arm.positions - [0.3, -0.5]).max() < 1e-6

or without pytest, ``with simulated_arm(**parameters) as arm: ...``. Each arm is isolated
(a ``ROS_DOMAIN_ID`` of its own, discovery on LOCALHOST) and runs in lockstep by default.
This module is the pytest plugin (entry point ``pytest11``) and is lazy: importing it
imports neither rclpy nor numpy. (PYTEST_DONT_REWRITE: it has no asserts to rewrite, and
conftest.py files import it before pytest registers it.)
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING

from .domain import DOMAIN_IDS, DomainClaim, claim_domain_id

if TYPE_CHECKING:  # pragma: no cover
    from .arm import Arm, NoAnswer
    from .recording import Recording

__all__ = ["simulated_arm", "claim_domain_id", "DomainClaim", "Arm", "Recording", "NoAnswer",
           "plugins_unless_installed", "DOMAIN_IDS"]

#: The module to give ``pytest -p`` (or ``pytest_plugins``) when the package is not installed.
PLUGIN = "twor_sim.testing"


def plugins_unless_installed() -> list[str]:
    """``[PLUGIN]`` when the package's ``pytest11`` entry point is not installed (a source
    checkout on ``PYTHONPATH``), else ``[]`` (pytest loads it already; naming it twice
    would register it twice). For ``pytest_plugins = ...`` in a top-level conftest.py."""
    from importlib.metadata import entry_points

    installed = any(ep.value == PLUGIN for ep in entry_points(group="pytest11"))
    return [] if installed else [PLUGIN]


@contextlib.contextmanager
def simulated_arm(**parameters) -> Iterator[Arm]:
    """An isolated simulated arm: yields a started :class:`~twor_sim.testing.arm.Arm`,
    and leaves no node, thread, context or domain claim behind on exit (also on error).
    ``parameters`` are the simulator's, with the kit's defaults
    (:func:`~twor_sim.testing.parameters.simulator_overrides`); an unknown or invalid one
    raises ``ValueError`` with the simulator's sentence before anything runs.
    """
    from .arm import Arm

    with Arm(parameters) as arm:
        yield arm


def __getattr__(name: str):
    """``Arm``, ``NoAnswer`` (with rclpy) and ``Recording`` (with numpy): imported on first use."""
    if name in ("Arm", "NoAnswer"):
        from . import arm
        return getattr(arm, name)
    if name == "Recording":
        from . import recording
        return getattr(recording, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ----------------------------------------------------------------------- pytest plugin
try:
    import pytest
except ImportError:  # the kit without pytest: simulated_arm() still works
    pytest = None

if pytest is not None:

    @pytest.fixture
    def twor_arm():
        """A factory: ``twor_arm(**parameters)`` returns a started arm (see
        :func:`simulated_arm`); every arm it made is cleaned up after the test, passed or
        failed."""
        with contextlib.ExitStack() as stack:
            yield lambda **parameters: stack.enter_context(simulated_arm(**parameters))
