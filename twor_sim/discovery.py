"""The DDS discovery environment every process the project starts gets (ROS-free, no rclpy).

Fast DDS 3.2.2 (the Kilted wheels) sends a new participant's first announcement before it
registers its receivers; a running participant's one reply that lands in that window is
dropped, and the two meet at its next periodic announcement, up to 3 s later: a subscriber
started first loses every sample published until then. ``config/fastdds_discovery.xml`` shortens the
period to 0.5 s (late matches ≤ ~0.9 s). docs/networking.md, "The late match", has the
measurements and the cost.

:func:`discovery_env` is the one place that decides it: the profile, unless the user named a
Fast DDS profile of their own (``FASTDDS_DEFAULT_PROFILES_FILE`` or the older
``FASTRTPS_DEFAULT_PROFILES_FILE``), which always wins. :func:`apply` puts it into this
process's environment (before its first participant: Fast DDS reads the file once per process).

>>> discovery_env({"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"})
{}
>>> discovery_env({"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"})
{}
>>> list(discovery_env({}))
['FASTDDS_DEFAULT_PROFILES_FILE']
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path

__all__ = ["PROFILE", "PROFILE_VARIABLES", "profile_path", "discovery_env", "apply"]

#: The profile's file name, in config/ (source tree) and share/twor_sim/config/ (installed).
PROFILE = "fastdds_discovery.xml"
#: The variables Fast DDS reads a default profile file from; either one set: the user's choice.
PROFILE_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


def profile_path() -> Path | None:
    """The shipped profile: ``config/`` next to this package (source tree, ``pip install -e``),
    else ``share/twor_sim/config/`` under a prefix this package is installed in (colcon, pip);
    None where neither exists."""
    package = Path(__file__).resolve().parent
    source = package.parent / "config" / PROFILE
    if source.is_file():
        return source
    for prefix in package.parents:  # <prefix>/lib/python3.X/site-packages/twor_sim
        installed = prefix / "share" / "twor_sim" / "config" / PROFILE
        if installed.is_file():
            return installed
    return None


def discovery_env(environ: Mapping[str, str] | None = None) -> dict[str, str]:
    """The variables to add to ``environ`` (default: this process's) for a process the project
    starts: ``{"FASTDDS_DEFAULT_PROFILES_FILE": <the shipped profile>}``, or nothing when
    ``environ`` names a profile already (or the profile is not found)."""
    environ = os.environ if environ is None else environ
    if any(environ.get(name) for name in PROFILE_VARIABLES):
        return {}
    path = profile_path()
    return {PROFILE_VARIABLES[0]: str(path)} if path is not None else {}


def apply(environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Add :func:`discovery_env` to ``environ`` (default: ``os.environ``, where Fast DDS reads
    it at this process's first participant); returns what was added."""
    environ = os.environ if environ is None else environ
    added = discovery_env(environ)
    environ.update(added)
    return added
