"""The one place the envs touch the simulator's sample loop: the core's
:class:`~twor_sim.sim.sample_loop.SampleLoop`, the loop ``simulator_node`` drives, here
driven one sample per env step (no wall time: its clock stands at 0)."""

from __future__ import annotations

from ..sim.config import SimConfig
from ..sim.sample_loop import Sample, SampleLoop
from ..sim.time_modes import Timing

__all__ = ["Sample", "make_loop"]


def make_loop(config: SimConfig, timing: Timing) -> SampleLoop:
    """A new sample loop at t = 0 for one episode: ``loop.publish()`` is the initial sample
    (the sensors' first draw), ``loop.command(effort)`` takes a command (raises
    CommandRejected), ``loop.step_sample()`` runs to the next sample boundary (raises
    StateDiverged)."""
    return SampleLoop(config, timing, clock=_no_clock)


def _no_clock() -> int:
    return 0
