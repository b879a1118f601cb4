"""The launch files' argument tables in docs/, rendered from twor_sim/launch_args.py: the records
each launch file declares (one source per fact). ``python -m tools.param_tables`` writes them
between their markers with the parameter tables; this module only renders them.
"""

from __future__ import annotations

import re
from pathlib import Path

from twor_sim import launch_args

#: Each launch file whose argument table docs/ holds -> the name of its list in twor_sim.launch_args.
LAUNCH_FILES = {"launch/twor_sim.launch.py": "TWOR_SIM",
                "launch/twor_sim_ros2_control.launch.py": "ROS2_CONTROL"}

HEADER = ("| launch argument | default | choices | description (`--show-args`) |\n"
          "|---|---|---|---|")

#: A default in the package's share directory: the path inside it.
_INSTALLED = re.compile(re.escape(launch_args.SHARE) + "/(.+)")


def arguments(launch_file: str) -> tuple[launch_args.Argument, ...]:
    """The arguments ``launch_file`` (a path under the repository) declares, in its order."""
    return getattr(launch_args, LAUNCH_FILES[launch_file])


def _cell(text: str) -> str:
    """Plain text in a table cell: ``|``, ``*`` (/**), ``~`` and ``<`` (<namespace>) taken literally."""
    return re.sub(r"([\\|*~<])", r"\\\1", text)


def _code(text: str) -> str:
    return f"`{text}`" if text else "`''`"


def _default_cell(default: str) -> str:
    installed = _INSTALLED.fullmatch(default)
    if installed:
        return f"the installed `{installed[1]}` (in `ros2 pkg prefix --share twor_sim`)"
    return _code(default)


def table(launch_file: str) -> str:
    """The argument table of ``launch_file``."""
    rows = [HEADER]
    for a in arguments(launch_file):
        choices = ", ".join(_code(c) for c in a.choices) if a.choices else ""
        rows.append(f"| `{a.name}` | {_default_cell(a.default)} | {choices} | {_cell(a.description)} |")
    return "\n".join(rows)


def table_name(launch_file: str) -> str:
    """The table's name in its markers: ``<file name> arguments``."""
    return f"{Path(launch_file).name} arguments"


#: Every launch table: its name in the markers -> the launch file it is of.
TABLES = {table_name(f): f for f in LAUNCH_FILES}
