"""``python -m twor_sim``: the release table of :mod:`twor_sim.cli` (no ROS needed)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
