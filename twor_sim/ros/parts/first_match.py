"""One info line when a publisher first matches a subscriber, and how long after its first
message (the simulator's ``joint_states``): a subscriber that was up first but matched late
(Fast DDS's late match, docs/networking.md "The late match") shows up as a number in the log
instead of a guess. Imports no rclpy: the publisher and the logger are passed in.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["FirstMatch"]


class FirstMatch:
    """Watches ``publisher`` (``get_subscription_count()``) from its first message on, until its
    first subscriber: then ``info`` gets one line. :meth:`published` returns ``self`` while it is
    still watching and None once it has said it (so a caller keeps ``watch = watch and
    watch.published()``: one attribute test per message afterwards)."""

    def __init__(self, publisher, topic: str, info: Callable[[str], None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._publisher = publisher
        self._topic = topic
        self._info = info
        self._clock = clock
        self._first: float | None = None
        self._messages = 0

    def published(self) -> FirstMatch | None:
        """Call after each message published on the watched publisher."""
        now = self._clock()
        if self._first is None:
            self._first = now
        self._messages += 1
        if not self._publisher.get_subscription_count():
            return self
        after = now - self._first
        unheard = self._messages - 1
        self._info(f"{self._topic}: first subscriber matched {after:.3f} s after the first sample"
                   + (f" ({unheard} sample{'s' * (unheard != 1)} went to no one; a subscriber started "
                      "earlier missed them: docs/networking.md, 'The late match')" if unheard else ""))
        return None
