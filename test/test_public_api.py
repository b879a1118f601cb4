"""The package's public face: ``from twor_sim import ...`` for the ROS-free API (docs/python-api.md),
and nothing heavy imported by ``import twor_sim``."""

import importlib
import subprocess
import sys

import pytest

import twor_sim


def test_every_public_name_resolves_to_the_object_of_its_module():
    for name in twor_sim.__all__:
        value = getattr(twor_sim, name)
        assert value is getattr(importlib.import_module(f"twor_sim.{twor_sim._WHERE[name]}"), name)
    with pytest.raises(AttributeError):
        twor_sim.no_such_name  # noqa: B018


def test_importing_the_package_imports_neither_numpy_nor_rclpy():
    code = "import sys, twor_sim; print('numpy' in sys.modules, 'rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]

