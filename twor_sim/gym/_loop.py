"""The one place the envs touch the simulator's sample loop.

It is :class:`twor_sim.sim.sample_loop.SampleLoop`'s API (the core's loop, being moved there
on main), emulated with today's pieces exactly as ``SimulatorNode`` runs one lockstep sample,
so the floats are the node's. Once the core loop lands, this module becomes
``from ..sim.sample_loop import Sample, SampleLoop``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..sim.config import SimConfig
from ..sim.sensors import Sensors
from ..sim.simulation import Simulator
from ..sim.time_modes import Timing

__all__ = ["Sample", "SampleLoop"]


@dataclass(frozen=True, slots=True)
class Sample:
    """One sample: simulated time (integer ns), the true state, what ``joint_states`` carries
    (measured), the torque applied over the steps that led here, the command status."""

    time_ns: int
    positions: tuple[float, float]
    velocities: tuple[float, float]
    measured_positions: tuple[float, float]
    measured_velocities: tuple[float, float]
    effort: tuple[float, float]
    status: str


class SampleLoop:
    """One arm's sample loop: Simulator + Sensors + the publish schedule (no wall time)."""

    def __init__(self, config: SimConfig, timing: Timing, on_sample=None, *, now_ns: int = 0) -> None:
        self.config, self.timing = config, timing
        self._schedule = timing.schedule
        self.sim = Simulator(config, schedule=self._schedule)
        self.sensors = Sensors(config.sensors)

    def _sample(self) -> Sample:
        sim = self.sim
        q, v = sim.positions, sim.velocities
        mq, mv = self.sensors.measure(q, v) if self.sensors.active else (q, v)
        return Sample(sim.time_ns, q, v, mq, mv, sim.last_applied_effort, sim.command_status)

    def initial_sample(self) -> Sample:
        """The state at t = 0, measured (the sensors' first draw)."""
        return self._sample()

    def command(self, effort) -> None:
        """Take a torque command (raises CommandRejected, changing nothing, as the node's)."""
        self.sim.set_command(effort)

    def step_sample(self) -> Sample:
        """Run to the next sample boundary (raises StateDiverged) and return that sample."""
        sim = self.sim
        sim.step(self._schedule.next_publish_step(sim.steps) - sim.steps)
        return self._sample()

    def reset(self) -> None:
        """Back to the initial state, the sensors' sequence restarted."""
        self.sim.reset()
        self.sensors.reset()
