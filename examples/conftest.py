"""Enables twor_sim's pytest plugin (fixture ``twor_arm``) when twor_sim is importable but
not installed as a package (a source checkout on PYTHONPATH). An installed twor_sim (pip,
or colcon + ``source install/setup.bash``) registers it through its ``pytest11`` entry
point, and naming it again would register it twice: then this is empty."""

from twor_sim.testing import plugins_unless_installed

pytest_plugins = plugins_unless_installed()
