"""twor_sim's benchmark suite (not part of the tests): ``make bench`` or ``python -m bench.run``.

Figures are medians of repeats, each set beside a baseline measured in the same run.
See bench/RESULTS.md for the figures on the project's machines, and run.py for the flags.
"""
