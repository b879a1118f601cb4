"""An arm's own piece of the ROS graph: a ``ROS_DOMAIN_ID`` no other arm (or test run) on this
machine holds (:func:`claim_domain_id`, an flock per id), and an rclpy context on it with
discovery on LOCALHOST for its ``rclpy.init`` only (:func:`isolated_context`), whatever the
environment says, and the project's discovery profile (:mod:`twor_sim.discovery`: 0.5 s
announcements) unless a profile is named. Importing this module imports no rclpy.
"""

from __future__ import annotations

import fcntl
import os
import threading
from dataclasses import dataclass

from .. import discovery

__all__ = ["DOMAIN_IDS", "DomainClaim", "claim_domain_id", "isolated_context"]

#: The domain ids the kit hands out: clear of 0, of the Makefile's 42 and 43, below Fast DDS's 233.
DOMAIN_IDS = range(110, 210)
#: The flock file of a claimed id.
_LOCK_PATH = "/tmp/twor_sim_test_domain_{}.lock"
#: The environment variable rcl_init reads the discovery range from.
_DISCOVERY = "ROS_AUTOMATIC_DISCOVERY_RANGE"
#: Held while the environment is changed for one ``rclpy.init``.
_ENV_LOCK = threading.Lock()


@dataclass
class DomainClaim:
    """A ROS domain id held (an flock on ``/tmp/twor_sim_test_domain_<id>.lock``) until
    :meth:`release` or the end of the process; usable as a context manager."""

    id: int
    _fd: int | None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # drops the flock
            self._fd = None

    def __enter__(self) -> DomainClaim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def claim_domain_id(ids: range = DOMAIN_IDS) -> DomainClaim:
    """A ROS domain id no other claimant on this machine holds, from ``ids``.

    An flock per id (on an open file description, so two claims of one process conflict
    too), tried from a start that depends on the process id; raises ``RuntimeError``
    when all are taken.

    >>> with claim_domain_id() as a, claim_domain_id() as b:
    ...     a.id != b.id and a.id in DOMAIN_IDS and b.id in DOMAIN_IDS
    True
    """
    first = os.getpid() % len(ids)
    for i in range(len(ids)):
        domain = ids[(first + i) % len(ids)]
        fd = os.open(_LOCK_PATH.format(domain), os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainClaim(domain, fd)
    raise RuntimeError(f"no free ROS domain id in {ids.start}..{ids.stop - 1}: "
                       "every one is held by another test run on this machine")


def isolated_context(domain_id: int):
    """A new, initialised rclpy context on ``domain_id``, discovery on LOCALHOST (read by
    rcl_init: the environment is set for that call only, under a lock, and put back).
    The project's discovery profile is added to the process's environment and kept, unless
    ``FASTDDS_DEFAULT_PROFILES_FILE``/``FASTRTPS_DEFAULT_PROFILES_FILE`` is set (Fast DDS reads
    it at the process's first participant, which rmw creates with the first node, after this)."""
    import rclpy

    context = rclpy.Context()
    with _ENV_LOCK:
        discovery.apply()
        before = os.environ.get(_DISCOVERY)
        os.environ[_DISCOVERY] = "LOCALHOST"
        try:
            rclpy.init(context=context, domain_id=domain_id)
        finally:
            if before is None:
                del os.environ[_DISCOVERY]
            else:
                os.environ[_DISCOVERY] = before
    return context
