"""Deprecated aliases of the modules that moved in round 4: each old import path still works,
gives the new module's names (and old names of renamed classes) and warns once
(``DeprecationWarning``).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings

#: old module -> (new module, {old name: new name})
MOVED: dict[str, tuple[str, dict[str, str]]] = {
    "twor_sim.ros.entry": ("twor_sim.ros.process.entry", {}),
    "twor_sim.ros.signals": ("twor_sim.ros.process.signals", {}),
    "twor_sim.ros.runtime": ("twor_sim.ros.process.runtime", {}),
    "twor_sim.ros.answer_path": ("twor_sim.ros.process.subscription_thread",
                                 {"AnswerPath": "ThreadedSubscriptions",
                                  "AnswerThread": "SubscriptionThread"}),
    "twor_sim.ros.binding": ("twor_sim.ros.params.binding", {}),
    "twor_sim.ros.parameter_services": ("twor_sim.ros.params.services", {}),
    "twor_sim.ros.overrides": ("twor_sim.ros.params.overrides", {}),
    "twor_sim.ros.robot_params": ("twor_sim.ros.params.robot", {}),
    "twor_sim.ros.simulator_params": ("twor_sim.ros.params.simulator", {}),
    "twor_sim.ros.viewer_params": ("twor_sim.ros.params.viewer", {}),
    "twor_sim.ros.sample_output": ("twor_sim.ros.parts.sample_output", {}),
    "twor_sim.ros.diagnostics": ("twor_sim.ros.parts.diagnostics", {}),
    "twor_sim.ros.viewer_inputs": ("twor_sim.ros.parts.viewer_inputs", {}),
    "twor_sim.ros.fleet_view": ("twor_sim.ros.parts.fleet_page", {}),
    "twor_sim.ros.remote": ("twor_sim.ros.parts.arm_controls", {"Remote": "ArmControls"}),
    "twor_sim.sim.health": ("twor_sim.sim.status", {"HealthMonitor": "StatusMonitor"}),
}


class _Alias(importlib.abc.Loader):
    def __init__(self, new: str, renamed: dict[str, str]) -> None:
        self._new, self._renamed = new, renamed

    def exec_module(self, module) -> None:
        warnings.warn(f"{module.__name__} is now {self._new}; the old name will go",
                      DeprecationWarning, stacklevel=2)
        target = importlib.import_module(self._new)
        module.__dict__.update({k: v for k, v in vars(target).items() if not k.startswith("__")})
        module.__dict__.update({old: getattr(target, new) for old, new in self._renamed.items()})
        module.__all__ = [*getattr(target, "__all__", ()), *self._renamed]


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(name, _Alias(*MOVED[name]))


def install() -> None:
    """Put the aliases on the import path (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
