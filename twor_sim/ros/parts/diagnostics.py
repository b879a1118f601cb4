"""The simulator's :class:`~twor_sim.sim.status.Status` as a ``diagnostic_msgs/DiagnosticArray``
(docs/interface.md, "Diagnostics"): one status named after the node, hardware_id ``twor_sim``."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

from ...sim.status import Status

__all__ = ["HARDWARE_ID", "diagnostic_array"]

#: The ``hardware_id`` of every status the package publishes on /diagnostics.
HARDWARE_ID = "twor_sim"


def diagnostic_array(status: Status, name: str, stamp: Time) -> DiagnosticArray:
    """``name`` is the node's fully qualified name (``/simulator``, with its namespace)."""
    return DiagnosticArray(header=Header(stamp=stamp), status=[DiagnosticStatus(
        level=bytes([status.level]), name=name, message=status.message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=v) for k, v in status.values])])
