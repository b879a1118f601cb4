"""The imperfections in the core (docs/interface.md, "Imperfections"): the encoders' noise
and resolution (twor_sim.sim.sensors), the command delay (Simulator with command_delay,
twor_sim.sim.delay), friction and stops in the Simulator, and SimConfig's refusals.

References: numpy's default_rng(seed) drawn here in the specified order; a zero-delay
sampled loop with τ_k = controller(x_{k−d}); the stepper itself (held to a textbook RK4 in
test/model/test_joint_loads.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twor_sim.model.dynamics import ArmParams, make_gravity
from twor_sim.model.integrators import make_stepper
from twor_sim.model.joint_loads import JointLoads
from twor_sim.sim.pacing import PublishSchedule
from twor_sim.sim.sensors import SensorConfig, Sensors
from twor_sim.sim.simulation import CommandStatus, SimConfig, Simulator
from twor_sim.validation import InvalidValue

INF = math.inf


# ------------------------------------------------------------------------------ noise


def test_published_minus_true_is_sigma_times_the_seeded_normals_in_order():
    sp, sv = (1e-3, 2e-3), (0.05, 0.01)
    sensors = Sensors(SensorConfig(position_noise=sp, velocity_noise=sv, noise_seed=7))
    rng = np.random.default_rng(7)
    true = np.random.default_rng(1).uniform(-3, 3, (50, 4))
    for x in true:
        pos, vel = sensors.measure(x[:2], x[2:])
        n = rng.standard_normal(4)
        np.testing.assert_allclose(np.subtract(pos, x[:2]), np.multiply(sp, n[:2]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.subtract(vel, x[2:]), np.multiply(sv, n[2:]), rtol=0, atol=1e-12)


def test_quantised_positions_are_multiples_of_the_resolution_nearest_the_noisy_value():
    r = (2 * math.pi / 4096, 1e-3)  # a 12-bit encoder on joint 1
    sensors = Sensors(SensorConfig(position_noise=(1e-3, 0.0), encoder_resolution=r, noise_seed=3))
    rng = np.random.default_rng(3)
    for x in np.random.default_rng(2).uniform(-3, 3, (100, 2)):
        pos, _ = sensors.measure(x, (0.0, 0.0))
        n = rng.standard_normal(4)
        for i in range(2):
            counts = pos[i] / r[i]
            assert abs(counts - round(counts)) < 1e-9
            noisy = x[i] + (1e-3 if i == 0 else 0.0) * n[i]
            assert abs(pos[i] - noisy) <= r[i] / 2 + 1e-15


def test_reset_and_a_new_seed_restart_the_sequence_other_changes_do_not():
    c = SensorConfig(position_noise=(1.0, 1.0), noise_seed=5)
    s = Sensors(c)
    first = [s.measure((0.0, 0.0), (0.0, 0.0)) for _ in range(3)]
    s.reset()
    assert [s.measure((0.0, 0.0), (0.0, 0.0)) for _ in range(3)] == first
    s.reconfigure(SensorConfig(position_noise=(1.0, 1.0), velocity_noise=(1.0, 0.0), noise_seed=5))
    fourth = s.measure((0.0, 0.0), (0.0, 0.0))[0]
    assert fourth == tuple(np.random.default_rng(5).standard_normal((4, 4))[3, :2])  # went on
    s.reconfigure(SensorConfig(position_noise=(1.0, 1.0), noise_seed=6))
    assert s.measure((0.0, 0.0), (0.0, 0.0))[0] == tuple(np.random.default_rng(6).standard_normal(4)[:2])


def test_nothing_is_drawn_while_all_are_zero():
    s = Sensors(SensorConfig(noise_seed=9))
    for _ in range(5):
        assert s.measure((0.1, 0.2), (0.3, 0.4)) == ((0.1, 0.2), (0.3, 0.4))
    s.reconfigure(SensorConfig(position_noise=(1.0, 0.0), noise_seed=9))
    assert s.measure((0.0, 0.0), (0.0, 0.0))[0][0] == np.random.default_rng(9).standard_normal(4)[0]


# ------------------------------------------------------------------------------ delay

ARM = ArmParams(1.0, 1.0, 1.0, 1.0)
KP, KD, TARGET = (60.0, 40.0), (8.0, 5.0), (0.6, -0.4)


def controller(q, dq):
    """PD + G to TARGET (on floats)."""
    g1, g2 = make_gravity(ARM)(q[0], q[1])
    return (g1 + KP[0] * (TARGET[0] - q[0]) - KD[0] * dq[0], g2 + KP[1] * (TARGET[1] - q[1]) - KD[1] * dq[1])


def sampled_loop(sim: Simulator, samples: int, steps_per_sample: int, command):
    """Sample k: the state x_k, then the command of ``command(k, history)`` (None: none)."""
    history = []
    for k in range(samples):
        history.append((*sim.positions, *sim.velocities))
        tau = command(k, history)
        if tau is not None:
            sim.set_command(tau)
        sim.step(steps_per_sample)
    return np.array(history)


@pytest.mark.parametrize("publish_rate", [100.0, 1000.0])
def test_a_delayed_loop_is_the_zero_delay_loop_fed_the_state_d_samples_old(publish_rate):
    d, samples = 3, 300
    per = int(1000.0 / publish_rate)
    config = SimConfig(initial_positions=(0.0, 0.0), command_timeout=0.0)
    delayed = Simulator(replace_delay(config, d), schedule=PublishSchedule(1000.0, publish_rate))
    got = sampled_loop(delayed, samples, per, lambda k, h: controller(h[k][:2], h[k][2:]))
    plain = Simulator(config)
    ref = sampled_loop(plain, samples, per,
                       lambda k, h: (0.0, 0.0) if k < d else controller(h[k - d][:2], h[k - d][2:]))
    assert np.abs(got - ref).max() <= 1e-9
    assert np.abs(got[:, 0]).max() > 0.3  # (a loop that does something: towards θ1* = 0.6)


def replace_delay(config: SimConfig, d: int) -> SimConfig:
    from dataclasses import replace
    return replace(config, command_delay=d)


def test_command_timeout_acts_on_the_delayed_stream():
    """With a delay of 2 samples (10 steps each) and a 30-step timeout, one command taken at
    step 0 is in force over steps [20, 50) and 0 before and after."""
    c = SimConfig(params=ArmParams(1.0, 1.0, 1.0, 1.0, g=0.0), command_timeout=0.03, command_delay=2)
    sim = Simulator(c, schedule=PublishSchedule(1000.0, 100.0))
    sim.set_command((1.0, 0.0))
    seen = []
    for _ in range(7):
        sim.step(10)
        seen.append((sim.last_applied_effort[0], sim.command_status))
    assert [e for e, _ in seen] == [0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0]
    assert seen[-1][1] == CommandStatus.TIMED_OUT and sim.pending_commands == 0


def test_with_wait_for_command_the_arm_is_held_until_the_first_delayed_command_comes_due():
    c = SimConfig(initial_positions=(0.3, 0.0), wait_for_command=True, command_delay=1)
    sim = Simulator(c, schedule=PublishSchedule(1000.0, 100.0))
    sim.set_command((0.0, 0.0))
    sim.step(9)
    assert sim.command_status == CommandStatus.HELD
    sim.step(1)  # the boundary at which it comes due: in force for the next step
    assert sim.command_status == CommandStatus.ACTIVE and sim.positions == (0.3, 0.0)
    sim.step(10)
    assert sim.positions[0] < 0.3  # falling


def test_reset_empties_the_delay_line():
    sim = Simulator(SimConfig(command_delay=5, command_timeout=0.0))
    sim.set_command((1.0, 1.0))
    assert sim.pending_commands == 1
    sim.reset()
    sim.step(10)
    assert sim.pending_commands == 0 and sim.last_command is None and sim.last_applied_effort == (0.0, 0.0)


def test_commands_taken_at_one_boundary_the_last_wins_and_later_ones_follow_in_order():
    sim = Simulator(SimConfig(params=ArmParams(1, 1, 1, 1, g=0.0), command_delay=2, command_timeout=0.0))
    sim.set_command((1.0, 0.0))
    sim.set_command((2.0, 0.0))
    sim.step(1)
    sim.set_command((3.0, 0.0))
    applied = []
    for _ in range(4):
        sim.step(1)
        applied.append(sim.last_applied_effort[0])
    assert applied == [0.0, 2.0, 3.0, 3.0]


# ---------------------------------------------------------------- friction and stops, config


def test_the_simulator_steps_with_friction_and_stops_exactly_as_the_stepper():
    c = SimConfig(coulomb_friction=(0.5, 0.2), position_limits=(-1.0, 1.0, -0.5, 0.5),
                  initial_positions=(0.0, 0.4), command_timeout=0.0)
    sim = Simulator(c)
    sim.set_command((3.0, 0.0))
    sim.step(2000)
    step = make_stepper("rk4", c.params, c.dt, joints=JointLoads(
        coulomb_friction=(0.5, 0.2), position_limits=(-1.0, 1.0, -0.5, 0.5)))
    s = (0.0, 0.4, 0.0, 0.0)
    for _ in range(2000):
        s = step(*s, 3.0, 0.0)
    assert (*sim.positions, *sim.velocities) == s
    (f1, f2), (l1, l2) = sim.joint_torques()
    assert s[0] < -1.0 and s[1] < -0.5 and l1 > 0.0 and l2 > 0.0  # fallen onto both lower stops


@pytest.mark.parametrize("field, changes", [
    ("position_limits", {"position_limits": (1.0, -1.0, -INF, INF)}),
    ("position_noise", {"position_noise": (-1e-3, 0.0)}),
    ("velocity_noise", {"velocity_noise": (0.0, math.nan)}),
    ("encoder_resolution", {"encoder_resolution": (-1.0, 0.0)}),
    ("noise_seed", {"noise_seed": -1}),
    ("noise_seed", {"noise_seed": 1.5}),
    ("command_delay", {"command_delay": -1}),
    ("command_delay", {"command_delay": True}),
    ("initial_positions", {"position_limits": (0.5, 1.0, -INF, INF)}),
    ("coulomb_friction", {"coulomb_friction": (0.0, -0.5)}),
    ("friction_velocity", {"friction_velocity": 0.0}),
    ("physics_rate", {"position_limits": (-1.0, 1.0, -INF, INF), "limit_stiffness": 1e6}),
    ("physics_rate", {"coulomb_friction": (5.0, 5.0)}),
])
def test_bad_imperfections_are_refused_naming_the_parameter(field, changes):
    with pytest.raises(InvalidValue) as e:
        SimConfig(**changes)
    assert e.value.field == field


def test_a_too_low_rate_is_refused_with_the_rate_needed_and_that_rate_is_accepted():
    with pytest.raises(InvalidValue) as e:
        SimConfig(coulomb_friction=(2.0, 2.0))
    assert "coulomb_friction" in e.value.problem and "friction_velocity" in e.value.problem
    needed = float(e.value.problem.split("at least ")[1].split(" ")[0])
    SimConfig(coulomb_friction=(2.0, 2.0), physics_rate=needed * 1.0001)


def test_the_default_config_is_the_ideal_arm():
    c = SimConfig()
    assert not c.joints.has_friction and not c.joints.has_limits and not c.sensors.active
    assert c.command_delay == 0


def test_diagnostics_carry_the_friction_and_stop_torques_and_which_joint_is_at_a_stop():
    from twor_sim.sim.status import Counters, simulator_status

    sim = Simulator(SimConfig(coulomb_friction=(0.5, 0.5), position_limits=(-1.0, 1.0, -INF, INF),
                              initial_positions=(-1.0, 0.0), command_delay=2))
    sim.step(300)  # fallen onto joint 1's lower stop, joint 2 swinging
    values = dict(simulator_status(sim, Counters(paused=False)).values)
    (f1, f2), (l1, l2) = sim.joint_torques()
    assert values["friction torque (N*m)"] == f"[{f1:.6g}, {f2:.6g}]"
    assert values["limit torque (N*m)"] == f"[{l1:.6g}, {l2:.6g}]" and l1 > 0.0 and l2 == 0.0
    assert values["at a stop"] == "joint1 lower"
    assert values["delayed commands waiting"] == "0"
    plain = dict(simulator_status(Simulator(SimConfig()), Counters(paused=False)).values)
    assert not {"friction torque (N*m)", "limit torque (N*m)", "at a stop"} & set(plain)  # off: not said
