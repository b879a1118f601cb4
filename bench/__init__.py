"""twor_sim's benchmark suite (not part of the tests): ``make bench`` or ``python -m bench.run``.

Figures are medians of repeats, each set beside a baseline measured in the same run.
See bench/RESULTS.md for the figures on the project's machines, and run.py for the flags.
"""

import signal as _signal

# Started by a script as ``cmd &`` (no job control), this process inherits SIGINT *ignored*,
# and so would every executable it starts: a SIGINT that reaches one while /bin/sh still runs
# its header is then discarded, as its parent asked (no program can undo that before it runs).
# The benches and the tests (test/conftest.py imports this) send SIGINT as a terminal's Ctrl-C
# or ``ros2 launch`` does, to children whose SIGINT is at its default: so put it back.
if _signal.getsignal(_signal.SIGINT) is _signal.SIG_IGN:
    _signal.signal(_signal.SIGINT, _signal.default_int_handler)
