"""twor_sim.control.trajectory and trajectory_follower (no ROS): validation, joint matching by name,
and the desired state against closed-form polynomials.

The oracle for each segment is the polynomial of the lowest degree that meets the boundary
conditions the two points give (positions; + velocities: cubic; + accelerations:
quintic), its coefficients found by solving the boundary conditions as a linear system
(oracles.boundary_polynomial), not from the formulas of joint_trajectory_controller that
the code transcribes.
"""

from __future__ import annotations

import numpy as np
import pytest

from oracles import boundary_polynomial
from twor_sim.control.trajectory import InvalidTrajectory, Trajectory, Waypoint
from twor_sim.control.trajectory_follower import Desired, TrajectoryFollower, interpolate

NAMES = ("joint1", "joint2")
S = 1_000_000_000  # ns per s
NAN, INF = float("nan"), float("inf")


def oracle(a: Waypoint, b: Waypoint, t_ns: int):
    """(θ, θ̇, θ̈) of both joints at t_ns between a and b, by what both points give."""
    cubic = a.velocities is not None and b.velocities is not None
    quintic = cubic and a.accelerations is not None and b.accelerations is not None
    out = []
    for i in range(2):
        def pick(w, i=i):
            return (w.positions[i], w.velocities[i] if cubic else None,
                    w.accelerations[i] if quintic else None)
        out.append(boundary_polynomial(a.time_ns / S, b.time_ns / S, pick(a), pick(b))(t_ns / S))
    return np.array(out).T  # rows: positions, velocities, accelerations


def close(desired: Desired, expected, tol=1e-9):
    np.testing.assert_allclose(np.array(desired), expected, rtol=0, atol=tol)


def random_points(rng, n, kind, t0_ns=0):
    times = t0_ns + np.cumsum(rng.integers(S // 4, 2 * S, n))
    pos = rng.uniform(-2, 2, (n, 2))
    vel = rng.uniform(-1, 1, (n, 2)) if kind in ("cubic", "quintic") else [[]] * n
    acc = rng.uniform(-3, 3, (n, 2)) if kind == "quintic" else [[]] * n
    return [int(t) for t in times], pos.tolist(), [list(v) for v in vel], [list(a) for a in acc]


# --------------------------------------------------------------------- interpolation


@pytest.mark.parametrize("kind", ["linear", "cubic", "quintic"])
def test_segments_match_the_closed_form_polynomial_including_the_ends(kind):
    rng = np.random.default_rng({"linear": 1, "cubic": 2, "quintic": 3}[kind])
    times, pos, vel, acc = random_points(rng, 6, kind, t0_ns=0)
    traj = Trajectory.build(NAMES, NAMES, [0] + times, [[0.0, 0.0]] + pos, [vel[0] and [0.0, 0.0]] + vel,
                            [acc[0] and [0.0, 0.0]] + acc)
    pts = traj.points
    for a, b in zip(pts, pts[1:]):
        span = b.time_ns - a.time_ns
        for elapsed in [0, span] + [int(x) for x in rng.integers(1, span, 5)]:
            close(interpolate(a, b, elapsed), oracle(a, b, a.time_ns + elapsed))
        # The ends are the points themselves, with what they give.
        end = interpolate(a, b, span)
        assert end.positions == pytest.approx(b.positions, abs=1e-12)
        if kind != "linear":
            assert end.velocities == pytest.approx(b.velocities, abs=1e-9)
        if kind == "quintic":
            assert end.accelerations == pytest.approx(b.accelerations, abs=1e-8)
            assert interpolate(a, b, 0).accelerations == pytest.approx(a.accelerations, abs=1e-12)


def test_the_degree_is_what_both_points_give():
    """quintic needs p, v, a at both ends; one end without a → cubic; one without v → linear
    (accelerations without velocities count for nothing, as in joint_trajectory_controller)."""
    full = Waypoint(0, (0.0, 1.0), (0.5, -0.5), (1.0, 2.0))
    cases = [
        (Waypoint(S, (1.0, 0.0), (0.0, 0.0), (0.0, 0.0)), "quintic"),
        (Waypoint(S, (1.0, 0.0), (0.0, 0.0)), "cubic"),
        (Waypoint(S, (1.0, 0.0), None, (0.0, 0.0)), "linear"),
        (Waypoint(S, (1.0, 0.0)), "linear"),
    ]
    for b, kind in cases:
        got = interpolate(full, b, S // 3)
        close(got, oracle(full, b, S // 3))
        if kind == "linear":
            assert got.velocities == pytest.approx((1.0, -1.0)) and got.accelerations == (0.0, 0.0)
    # Clipped outside the segment.
    b = cases[0][0]
    assert interpolate(full, b, -5) == interpolate(full, b, 0)
    assert interpolate(full, b, 2 * S) == interpolate(full, b, S)


# ------------------------------------------------------------------ the follower's time


def test_start_up_holds_the_first_measured_pose_then_moves_from_it():
    """Before the start time: the first measured pose at rest (later measurements do not
    move it). From the start to the first point: from that pose (at rest) to the point."""
    traj = Trajectory.build(NAMES, NAMES, [2 * S, 3 * S], [[1.0, -1.0], [0.0, 0.5]], [[0.0, 0.0], [0.0, 0.0]],
                            start_ns=5 * S)
    f = TrajectoryFollower()
    f.submit(traj, now_ns=None)
    q0 = (0.3, -0.5)
    assert f.desired(1 * S, q0) == Desired(q0, (0.0, 0.0), (0.0, 0.0))
    assert f.desired(4 * S, (9.0, 9.0)) == Desired(q0, (0.0, 0.0), (0.0, 0.0))  # held, not re-measured
    before = Waypoint(5 * S, q0, (0.0, 0.0), (0.0, 0.0))
    first = Waypoint(7 * S, (1.0, -1.0), (0.0, 0.0))  # cubic: the first point gives no accelerations
    for t in (5 * S, 5 * S + 1, 6 * S, 7 * S - 1):
        close(f.desired(t, (9.0, 9.0)), oracle(before, first, t))
    second = Waypoint(8 * S, (0.0, 0.5), (0.0, 0.0))
    for t in (7 * S, 7 * S + S // 4):  # then on from the first point to the second
        close(f.desired(t, (9.0, 9.0)), oracle(first, second, t))


def test_a_first_point_at_time_zero_jumps_to_it():
    traj = Trajectory.build(NAMES, ["joint2", "joint1"], [0, S], [[-1.0, 2.0], [0.0, 0.0]], start_ns=3 * S)
    f = TrajectoryFollower()
    f.submit(traj, now_ns=0)
    assert f.desired(3 * S - 1, (0.1, 0.2)).positions == (0.1, 0.2)
    jumped = f.desired(3 * S, (0.1, 0.2))
    assert jumped.positions == (2.0, -1.0)  # matched by name: joint1 is the second column
    assert jumped.velocities == pytest.approx((-2.0, 1.0))  # linear to the next point


def test_after_the_last_point_it_holds_that_position_at_rest():
    traj = Trajectory.build(NAMES, NAMES, [S, 2 * S], [[1.0, 1.0], [2.0, -2.0]], [[1.0, 1.0], [1.0, 1.0]],
                            [[0.5, 0.5], [0.5, 0.5]], start_ns=S)
    f = TrajectoryFollower()
    f.submit(traj, None)
    for t in (3 * S, 3 * S + 1, 100 * S):
        assert f.desired(t, (0.0, 0.0)) == Desired((2.0, -2.0), (0.0, 0.0), (0.0, 0.0))


def test_stamp_zero_starts_at_the_next_sample():
    traj = Trajectory.build(NAMES, NAMES, [S], [[1.0, 1.0]])
    f = TrajectoryFollower()
    f.desired(10 * S, (0.0, 0.0))
    f.submit(traj, now_ns=10 * S)
    assert f.desired(12 * S, (5.0, 5.0)).positions == (0.0, 0.0)  # the start is this sample: 12 s
    close(f.desired(12 * S + S // 2, (5.0, 5.0)),
          oracle(Waypoint(12 * S, (0.0, 0.0)), Waypoint(13 * S, (1.0, 1.0)), 12 * S + S // 2))


def test_a_new_trajectory_replaces_the_current_one_from_its_start_time():
    """A (quintic) runs; B, starting in its middle, takes over there, moving from A's state
    at B's start time (position, velocity, acceleration) to B's first point."""
    a = Trajectory.build(NAMES, NAMES, [0, 4 * S], [[0.0, 0.0], [2.0, -2.0]], [[0.0, 0.0], [0.0, 0.0]],
                         [[0.0, 0.0], [0.0, 0.0]], start_ns=S)
    b = Trajectory.build(NAMES, NAMES, [S], [[-1.0, 1.0]], [[0.0, 0.0]], [[0.0, 0.0]], start_ns=3 * S)
    f = TrajectoryFollower()
    f.desired(0, (0.0, 0.0))
    f.submit(a, 0)
    a0 = Waypoint(S, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    a1 = Waypoint(5 * S, (2.0, -2.0), (0.0, 0.0), (0.0, 0.0))
    close(f.desired(2 * S, (0.0, 0.0)), oracle(a0, a1, 2 * S))
    f.submit(b, 2 * S)
    close(f.desired(3 * S - 1, (0.0, 0.0)), oracle(a0, a1, 3 * S - 1))  # A goes on until B's start
    at_start = oracle(a0, a1, 3 * S)
    b0 = Waypoint(3 * S, *(tuple(row) for row in at_start))
    b1 = Waypoint(4 * S, (-1.0, 1.0), (0.0, 0.0), (0.0, 0.0))
    for t in (3 * S, 3 * S + S // 3, 4 * S - 1):
        close(f.desired(t, (0.0, 0.0)), oracle(b0, b1, t))
    assert f.desired(4 * S, (0.0, 0.0)) == Desired((-1.0, 1.0), (0.0, 0.0), (0.0, 0.0))


def test_trajectories_queued_ahead_take_over_in_turn():
    f = TrajectoryFollower()
    f.desired(0, (0.0, 0.0))
    for k in (1, 2, 3):
        f.submit(Trajectory.build(NAMES, NAMES, [0], [[float(k), 0.0]], start_ns=k * S), 0)
    got = [f.desired(t, (0.0, 0.0)).positions[0] for t in (S // 2, S, 2 * S - 1, 2 * S, 3 * S, 9 * S)]
    assert got == [0.0, 1.0, 1.0, 2.0, 3.0, 3.0]


def test_resubmitting_the_same_trajectory_changes_nothing():
    """Publishing a trajectory again (the same start time) leaves the plan as it was, also
    after it started: it starts from the state the first copy had at the start time."""
    traj = Trajectory.build(NAMES, NAMES, [S, 2 * S], [[1.0, 1.0], [0.5, 0.0]], start_ns=S)
    ref, f = TrajectoryFollower(), TrajectoryFollower()
    times = list(range(0, 4 * S, S // 10))
    ref.submit(traj, None)
    f.submit(traj, None)
    want = [ref.desired(t, (0.2, 0.2)) for t in times]
    got = []
    for t in times:
        if t % (S // 2) == 0 and t <= 3 * S:  # (until it ends: then it is refused)
            f.submit(traj, t)
        got.append(f.desired(t, (0.2, 0.2)))
    assert got == want


def test_sample_times_are_integer_nanoseconds():
    f = TrajectoryFollower()
    with pytest.raises(TypeError):
        f.desired(0.5, (0.0, 0.0))
    assert f.desired(np.int64(5), (0.0, 0.0)).positions == (0.0, 0.0)
    with pytest.raises(InvalidTrajectory, match="integer nanoseconds"):
        Trajectory.build(NAMES, NAMES, [0.5], [[0.0, 0.0]])


# -------------------------------------------------------------------------- refusals


@pytest.mark.parametrize("kwargs, reason", [
    (dict(names=["joint1", "joint2", "joint3"]), "unknown joint 'joint3'"),
    (dict(names=["joint1"], positions=[[0.0]]), "joint 'joint2' is missing"),
    (dict(names=["joint1", "joint1"]), "joint 'joint1' appears 2 times"),
    (dict(names=["joint1", 2]), "joint_names must be a list of strings"),
    (dict(positions=[[0.0, 0.0], [1.0]]), "point 1 has 1 positions for 2 joints"),
    (dict(positions=[[0.0, 0.0], []]), "point 1 has 0 positions for 2 joints"),
    (dict(velocities=[[0.0, 0.0], [1.0, 2.0, 3.0]]), "point 1 has 3 velocities for 2 joints"),
    (dict(accelerations=[[0.0], [0.0, 0.0]]), "point 0 has 1 accelerations for 2 joints"),
    (dict(efforts=[[0.0, 0.0, 0.0], []]), "point 0 has 3 efforts for 2 joints"),
    (dict(positions=[[0.0, NAN], [1.0, 1.0]]), "point 0: position of joint 'joint2' is nan"),
    (dict(velocities=[[], [INF, 0.0]]), "point 1: velocity of joint 'joint1' is inf"),
    (dict(accelerations=[[], [0.0, "x"]]), "point 1: acceleration of joint 'joint2' is 'x'"),
    (dict(times_ns=[S, S]), r"point 1's time_from_start \(1 s\) is not after point 0's \(1 s\)"),
    (dict(times_ns=[2 * S, S]), "is not after"),
    (dict(times_ns=[-1, S]), "point 0 has a negative time_from_start"),
    (dict(times_ns=[], positions=[], velocities=None), "has no points"),
    (dict(velocities=[[0.0, 0.0]]), "1 lists of velocities for 2 points"),
    (dict(start_ns=-S), "start time .* is negative"),
])
def test_invalid_trajectories_are_refused_with_the_reason(kwargs, reason):
    args = dict(joint_names=NAMES, names=list(NAMES), times_ns=[S, 2 * S], positions=[[0.0, 0.0], [1.0, 1.0]],
                velocities=[[], []], accelerations=None, efforts=None, start_ns=0)
    args.update(kwargs)
    with pytest.raises(InvalidTrajectory, match=reason):
        Trajectory.build(**args)


def test_a_trajectory_that_ends_in_the_past_is_refused_and_the_current_one_goes_on():
    f = TrajectoryFollower()
    f.desired(0, (0.0, 0.0))
    current = Trajectory.build(NAMES, NAMES, [10 * S], [[1.0, 1.0]], start_ns=S)
    f.submit(current, 0)
    before = f.desired(5 * S, (0.0, 0.0))
    old = Trajectory.build(NAMES, NAMES, [S], [[-3.0, -3.0]], start_ns=2 * S)  # ends at 3 s < 5 s
    with pytest.raises(InvalidTrajectory, match="ends in the past"):
        f.submit(old, 5 * S)
    ref = TrajectoryFollower()
    ref.desired(0, (0.0, 0.0))
    ref.submit(current, 0)
    for t in (5 * S, 6 * S, 20 * S):
        assert f.desired(t, (0.0, 0.0)) == ref.desired(t, (0.0, 0.0))
    assert before == ref.desired(5 * S, (0.0, 0.0))
