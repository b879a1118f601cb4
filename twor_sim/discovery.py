"""The DDS discovery environment every process the project starts gets (ROS-free, no rclpy).

Fast DDS 3.2.2 (the Kilted wheels) drops a running participant's one reply to a new one that
lands before the new one can receive; the two then meet at the next periodic announcement, up
to 3 s later. ``config/fastdds_discovery.xml`` shortens the period to 0.5 s (late matches
≤ ~0.9 s; docs/networking.md, "The late match").

:func:`discovery_env` is the one place that decides it: the profile, unless the user chose
Fast DDS's XML configuration (:func:`user_profile`: a profile file named, XML QoS asked for,
the default XML skipped, or a default profile file in the working directory), which always
wins. :func:`apply` puts it into this process's environment (before its first participant:
Fast DDS reads the file once per process); the executables do it themselves.

>>> discovery_env({"FASTDDS_DEFAULT_PROFILES_FILE": "/mine.xml"})
{}
>>> discovery_env({"RMW_FASTRTPS_USE_QOS_FROM_XML": "1"})
{}
>>> list(discovery_env({}, cwd="/"))
['FASTDDS_DEFAULT_PROFILES_FILE']
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path

__all__ = ["PROFILE", "PROFILE_VARIABLES", "USER_CHOICES", "DEFAULT_FILES", "profile_path", "user_profile",
           "discovery_env", "apply"]

#: The profile's file name, in config/ (source tree) and share/twor_sim/config/ (installed).
PROFILE = "fastdds_discovery.xml"
#: The variables Fast DDS reads a default profile file from; either one set: the user's choice.
PROFILE_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")
#: Other variables that say the user configures Fast DDS by XML themselves (set to anything
#: but empty): rmw_fastrtps takes the QoS from the XML profiles; Fast DDS skips its default
#: XML file.
USER_CHOICES = ("RMW_FASTRTPS_USE_QOS_FROM_XML", "SKIP_DEFAULT_XML_FILE")
#: The files Fast DDS loads from the working directory as default profiles.
DEFAULT_FILES = ("DEFAULT_FASTDDS_PROFILES.xml", "DEFAULT_FASTRTPS_PROFILES.xml")
_Path = str | os.PathLike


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


def user_profile(environ: Mapping[str, str] | None = None, cwd: _Path | None = None) -> str | None:
    """What in ``environ`` (default: this process's) or the working directory ``cwd``
    (default: this process's) shows a Fast DDS XML configuration of the user's own: the
    variable's or the file's name, or None."""
    environ = os.environ if environ is None else environ
    for name in (*PROFILE_VARIABLES, *USER_CHOICES):
        if environ.get(name):
            return name
    here = Path(os.getcwd() if cwd is None else cwd)
    return next((name for name in DEFAULT_FILES if (here / name).is_file()), None)


def discovery_env(environ: Mapping[str, str] | None = None, cwd: _Path | None = None) -> dict[str, str]:
    """The variables to add to ``environ`` (default: this process's) for a process the project
    starts (in ``cwd``, default: this process's): ``{"FASTDDS_DEFAULT_PROFILES_FILE": <the
    shipped profile>}``, or nothing when the user configures Fast DDS by XML
    (:func:`user_profile`) or the profile is not found."""
    if user_profile(environ, cwd) is not None:
        return {}
    path = profile_path()
    return {PROFILE_VARIABLES[0]: str(path)} if path is not None else {}


def apply(environ: MutableMapping[str, str] | None = None, cwd: _Path | None = None) -> dict[str, str]:
    """Add :func:`discovery_env` to ``environ`` (default: ``os.environ``, where Fast DDS reads
    it at this process's first participant); returns what was added."""
    environ = os.environ if environ is None else environ
    added = discovery_env(environ, cwd)
    environ.update(added)
    return added
