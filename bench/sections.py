"""The parts of a benchmark run, in the order they run: the one place that names them.

Each :class:`Section` says how to run the part (from a :class:`Run`: the flags of this
run), which rows it adds to the table, under what heading it is skipped or failed, and
whether it starts ROS nodes (those need psutil to measure them). ``bench.run``, the table
and the smoke test all read :data:`SECTIONS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from . import core, fleet_part, gym_envs, learn, loops, nodes, table


@dataclass
class Run:
    """What a part may need of this run: where to log, how long, the fleet's choices."""

    logdir: Path
    quick: bool = False
    memory_minutes: float = 2.0
    fleet_seconds: float | None = None
    fleet_arms: list = field(default_factory=lambda: [1, 2, 4, 8, 12, 16, 24, 32, 48])
    fleet_modes: list = field(default_factory=lambda: list(fleet_part.FLEET_MODES))

    @property
    def rounds(self) -> int:
        """Interleaved rounds of the fast and loop parts (2; 1 for ``--quick``)."""
        return 1 if self.quick else 2

    def seconds(self, full: float = 10.0) -> float:
        """A part's measuring window: ``full`` s, 1 s for ``--quick``."""
        return 1.0 if self.quick else full


@dataclass(frozen=True)
class Section:
    name: str
    run: Callable[[Run], dict]
    rows: Callable[[dict, table.Rows], None]
    title: str  # the row shown when the part was skipped or failed
    key: str  # a key that a finished part's results have
    ros: bool = True


SECTIONS: dict[str, Section] = {s.name: s for s in (
    Section("step", lambda r: core.bench_step(r.quick), table.step_rows, "RK4 step, one arm (µs)",
            "us_per_step", ros=False),
    Section("batch", lambda r: core.bench_batch(r.quick), table.batch_rows, "batch RK4 (arm-steps/s)",
            "by_n_arms", ros=False),
    Section("gym", lambda r: gym_envs.bench_gym(r.quick), table.gym_rows, "Gymnasium envs (env-steps/s)",
            "rates", ros=False),
    Section("learn", lambda r: learn.bench_learn(r.quick), learn.learn_rows,
            "Stable-Baselines3 learns the envs", "runs", ros=False),
    Section("node_cpu", lambda r: nodes.bench_node_cpu(r.logdir, r.seconds(20.0), r.rounds, r.quick),
            table.node_cpu_rows, "simulator_node CPU (% of a core)", "simulator_node"),
    Section("realtime", lambda r: nodes.bench_realtime(r.logdir, r.seconds(30.0)), table.realtime_rows,
            "real-time ceiling", "sim_per_wall"),
    Section("fast", lambda r: nodes.bench_fast(r.logdir, r.seconds(), r.rounds, r.quick), table.fast_rows,
            "fast mode",
            "sim_seconds_per_wall_second"),
    Section("latency", lambda r: loops.bench_latency(r.logdir, r.seconds()), table.latency_rows,
            "closed-loop latency", "defaults"),
    Section("memory", lambda r: loops.bench_memory(r.logdir, r.memory_minutes), table.memory_rows,
            "memory (RSS growth)", "simulator_node"),
    Section("lockstep", lambda r: loops.bench_lockstep(r.logdir, r.seconds(), r.rounds, r.quick),
            table.lockstep_rows,
            "lockstep / ping-pong floor", "lockstep"),
    Section("controllers", lambda r: loops.bench_controllers(r.logdir, r.seconds(), r.rounds),
            table.controllers_rows,
            "controllers' cost per answer", "echo"),
    Section("fleet", lambda r: fleet_part.bench_fleet(
        r.logdir, r.fleet_seconds if r.fleet_seconds is not None else (2.0 if r.quick else 20.0),
        r.fleet_arms, r.fleet_modes, start_at=1 if r.quick else 8), table.fleet_rows,
            "fleet (many arms)", "modes"),
)}


def table_rows(results: dict) -> list:
    """Rows of the summary table: what, figure, baseline, ratio, target, met."""
    rows = table.Rows()
    for s in SECTIONS.values():
        part = results.get(s.name, {})
        if s.key in part:
            s.rows(part, rows)
        else:
            rows.skipped(s.title, part)
    return list(rows)
