"""The command delay line: commands waiting for the sample boundary at which they act.

It holds (due step, command) pairs in order of due step: a command that would act at sample
boundary k acts at boundary k + d (``command_delay`` d, in sample periods). Integer steps
only: no clock here.

>>> line = DelayLine()
>>> [line.push(due, c) for due, c in [(30, (1.0, 0.0)), (40, (2.0, 0.0)), (40, (3.0, 0.0))]]
[30, 40, 40]
>>> line.next_due, len(line)
(30, 2)
>>> line.release(45)  # everything due by step 45: the last one is in force, since step 40
(40, (3.0, 0.0))
>>> line.next_due is None
True
"""

from __future__ import annotations

from collections import deque

__all__ = ["DelayLine", "due_step"]


class DelayLine:
    """Commands in order of the step at which they take effect."""

    def __init__(self) -> None:
        self._queue: deque[tuple[int, tuple[float, float]]] = deque()

    def __len__(self) -> int:
        return len(self._queue)

    @property
    def next_due(self) -> int | None:
        """The step at which the next command takes effect, None when the line is empty."""
        return self._queue[0][0] if self._queue else None

    def push(self, due: int, command: tuple[float, float]) -> int:
        """Queue ``command`` to take effect at step ``due``; returns the step it will. Never
        before a command already queued (after ``command_delay`` shrinks, a new command
        waits for the older ones); one due at the same step as the last replaces it (the
        later command wins a boundary, as without delay)."""
        q = self._queue
        if q and q[-1][0] >= due:
            due = q[-1][0]
            q[-1] = (due, command)
        else:
            q.append((due, command))
        return due

    def release(self, step: int) -> tuple[int, tuple[float, float]] | None:
        """Remove the commands due at or before ``step``; the last of them (its due step and
        command), or None if none is due."""
        q, last = self._queue, None
        while q and q[0][0] <= step:
            last = q.popleft()
        return last

    def snapshot(self) -> tuple:
        return tuple(self._queue)

    def restore(self, snapshot: tuple) -> None:
        self._queue = deque(snapshot)

    def clear(self) -> None:
        self._queue.clear()


def due_step(step: int, delay: int, next_boundary) -> int:
    """The step of the ``delay``-th sample boundary after ``step`` (``next_boundary(s)``:
    the first boundary strictly after s), i.e. boundary k + d for a command taken at
    boundary k.

    >>> due_step(20, 3, lambda s: (s // 10 + 1) * 10)
    50
    """
    for _ in range(delay):
        step = next_boundary(step)
    return step
