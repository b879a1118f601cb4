"""What each imperfection costs per step, beside the ideal step timed in the same rounds.

    .venv/bin/python -m bench.imperfections [--quick] [--json PATH]

* ``step``: one scalar RK4 step of one arm (``make_stepper``, the simulator's hot path) for
  the ideal arm and with Coulomb friction, with (finite, not touched) stops, with both, and
  with both while pressed into a stop (its spring-damper evaluated at every stage); the
  target is friction + stops ≤ 1.3× the ideal step. Symplectic Euler likewise.
* ``sample``: the simulator's ROS-free work for one sample at the defaults (1 kHz physics,
  100 Hz samples: ``Simulator.step(10)``, a command, the encoders' reading) with every
  imperfection off, and with all on (friction, stops, noise, resolution, a 3-sample delay);
  the node's publishing is the same in both but for ``~/true_joint_states``.
* ``node`` (``--node``): the CPU time of this process while a ``simulator`` node runs in
  real time at its defaults for a few wall seconds (its physics thread and an executor
  spinning it), every imperfection off vs all on, in alternating rounds (median of the
  per-round ratios). Needs rclpy; set ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE.

Figures are medians over interleaved rounds (bench/timing.py): a burst of load slows every
competitor of a round alike. The ratios are the figures to read.
"""

from __future__ import annotations

import argparse
import json
import math
import platform

from twor_sim.model.dynamics import ArmParams
from twor_sim.model.integrators import make_stepper
from twor_sim.model.joint_loads import JointLoads
from twor_sim.sim.pacing import PublishSchedule
from twor_sim.sim.sensors import Sensors
from twor_sim.sim.simulation import SimConfig, Simulator

from .timing import interleaved, summary

ARM = ArmParams(1.0, 1.0, 1.0, 1.0)
DT = 1e-3
START = (0.3, -0.5, 0.0, 0.0)
INF = math.inf
FRICTION = JointLoads(coulomb_friction=(0.5, 0.5))
STOPS = JointLoads(position_limits=(-2.5, 2.5, -2.5, 2.5))
BOTH = JointLoads(coulomb_friction=(0.5, 0.5), position_limits=(-2.5, 2.5, -2.5, 2.5))
PRESSED = JointLoads(coulomb_friction=(0.5, 0.5), position_limits=(-2.5, 0.2, -2.5, -0.6))


def stepping(name: str, joints: JointLoads | None, state=START):
    step = make_stepper(name, ARM, DT, joints=joints)

    def loop(n):
        s = state
        for _ in range(n):
            s = step(*s, 0.0, 0.0)

    return loop


def sample_loop(config: SimConfig):
    sim = Simulator(config, schedule=PublishSchedule(1000.0, 100.0))
    sensors = Sensors(config.sensors)
    cmd = (0.1, -0.1)

    def loop(n):
        for _ in range(n):
            sim.set_command(cmd)
            sim.step(10)
            sensors.measure(sim.positions, sim.velocities)

    return loop


ALL_ON = SimConfig(coulomb_friction=(0.5, 0.5), position_limits=(-2.5, 2.5, -2.5, 2.5),
                   position_noise=(1e-3, 1e-3), velocity_noise=(1e-2, 1e-2),
                   encoder_resolution=(2 * math.pi / 4096, 2 * math.pi / 4096), noise_seed=7, command_delay=3,
                   initial_positions=START[:2], command_timeout=0.0)
NONE = SimConfig(initial_positions=START[:2], command_timeout=0.0)


NODE_ALL_ON = {"coulomb_friction": [0.5, 0.5], "position_limits": [-2.5, 2.5, -2.5, 2.5],
               "position_noise": [1e-3, 1e-3], "velocity_noise": [1e-2, 1e-2],
               "encoder_resolution": [2 * math.pi / 4096] * 2, "noise_seed": 7, "command_delay": 3}


def node_cpu(params: dict, seconds: float) -> float:
    """CPU seconds per wall second of this process while a simulator node runs."""
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from twor_sim.ros.simulator_node import SimulatorNode

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = SimulatorNode(context=context, enable_rosout=False, parameter_overrides=[
            Parameter(k, value=v) for k, v in {"initial_positions": [0.3, -0.5], **params}.items()])
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        executor.spin_once(timeout_sec=0.2)  # settle
        wall0, cpu0 = time.monotonic(), time.process_time()
        while time.monotonic() - wall0 < seconds:
            executor.spin_once(timeout_sec=0.1)
        cpu = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        executor.remove_node(node)
        node.destroy_node()
        return cpu
    finally:
        rclpy.shutdown(context=context)


def run_node(quick: bool) -> dict:
    seconds, rounds = (2.0, 2) if quick else (5.0, 5)
    joints_only = {k: v for k, v in NODE_ALL_ON.items() if k in ("coulomb_friction", "position_limits")}
    none, on, joints = [], [], []
    for _ in range(rounds):
        none.append(node_cpu({}, seconds))
        on.append(node_cpu(NODE_ALL_ON, seconds))
        joints.append(node_cpu(joints_only, seconds))
    return {"method": f"{rounds} alternating rounds of {seconds:g} s wall, real time, process CPU time "
                      "(no subscriber on ~/true_joint_states)",
            "none_cpu_fraction": summary(none)["median"], "all_on_cpu_fraction": summary(on)["median"],
            "friction_and_stops_cpu_fraction": summary(joints)["median"],
            "ratio_per_round": summary([b / a for a, b in zip(none, on)])["median"],
            "friction_and_stops_ratio_per_round": summary([b / a for a, b in zip(none, joints)])["median"]}


def run(quick: bool) -> dict:
    seconds, rounds = (0.03, 5) if quick else (0.15, 15)
    out: dict = {"machine": platform.platform(), "method": f"median of {rounds} interleaved rounds, gc off"}
    for name in ("rk4", "symplectic_euler"):
        loops = {"ideal": stepping(name, None), "friction": stepping(name, FRICTION),
                 "stops": stepping(name, STOPS), "friction_and_stops": stepping(name, BOTH),
                 "friction_and_stops_pressed": stepping(name, PRESSED, (0.25, -0.55, 0.0, 0.0))}
        samples = interleaved(loops, seconds, rounds)
        ideal = summary(samples["ideal"], 1e6)["median"]
        out[name] = {k: {"us_per_step": summary(v, 1e6)["median"],
                         "ratio_to_ideal": summary(v, 1e6)["median"] / ideal,
                         "ratio_per_round": summary([a / b for a, b in zip(v, samples["ideal"])])["median"]}
                     for k, v in samples.items()}
    samples = interleaved({"none": sample_loop(NONE), "all_on": sample_loop(ALL_ON)}, seconds, rounds)
    none = summary(samples["none"], 1e6)["median"]
    out["sample"] = {k: {"us_per_sample": summary(v, 1e6)["median"],
                         "ratio_to_none": summary(v, 1e6)["median"] / none} for k, v in samples.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", help="write the results there too")
    ap.add_argument("--node", action="store_true", help="also the node's CPU (rclpy)")
    args = ap.parse_args()
    out = run(args.quick)
    if args.node:
        out["node"] = run_node(args.quick)
    for name in ("rk4", "symplectic_euler"):
        print(f"{name}: " + ", ".join(f"{k} {v['us_per_step']:.2f} us ({v['ratio_per_round']:.2f}x)"
                                      for k, v in out[name].items()))
    print("sample: " + ", ".join(f"{k} {v['us_per_sample']:.1f} us ({v['ratio_to_none']:.2f}x)"
                                 for k, v in out["sample"].items()))
    if "node" in out:
        n = out["node"]
        print(f"node CPU: none {100 * n['none_cpu_fraction']:.1f} % of a core, all on "
              f"{100 * n['all_on_cpu_fraction']:.1f} % ({n['ratio_per_round']:.2f}x per round), friction and "
              f"stops {100 * n['friction_and_stops_cpu_fraction']:.1f} % "
              f"({n['friction_and_stops_ratio_per_round']:.2f}x)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
