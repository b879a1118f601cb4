"""Enables twor_sim's pytest plugin (fixture ``twor_arm``) when twor_sim is importable but
not installed as a package (a source checkout on PYTHONPATH): an installed twor_sim
(pip, or colcon + ``source install/setup.bash``) registers it through its ``pytest11``
entry point, and naming it again would register it twice."""

from importlib.metadata import entry_points

if not any(ep.value == "twor_sim.testing" for ep in entry_points(group="pytest11")):
    pytest_plugins = ["twor_sim.testing"]
