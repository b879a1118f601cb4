"""The package's public face: ``from twor_sim import ...`` for the ROS-free API (docs/python-api.md),
nothing heavy imported by ``import twor_sim``, and the modules moved in round 4 still
importable under their old names, with a DeprecationWarning."""

import importlib
import subprocess
import sys
import warnings

import pytest

import twor_sim
from twor_sim._moved import MOVED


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


@pytest.mark.parametrize("old", sorted(MOVED))
def test_a_moved_module_is_importable_under_its_old_name_with_a_warning(old):
    new, renamed = MOVED[old]
    sys.modules.pop(old, None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        module = importlib.import_module(old)
    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught)
    target = importlib.import_module(new)
    for name in getattr(target, "__all__", ()):
        assert getattr(module, name) is getattr(target, name)
    for was, now in renamed.items():
        assert getattr(module, was) is getattr(target, now)
