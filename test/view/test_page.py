"""The viewer's page without ROS and without a browser (twor_sim.view.page, .scene, .server):
a real viser server on loopback, its scene and fields read back from the handles."""

import cmath
import math

import pytest

from twor_sim.model.dynamics import ArmParams
from twor_sim.validation import InvalidValue

pytest.importorskip("viser")

from twor_sim.view import server as serving  # noqa: E402
from twor_sim.view.page import Page  # noqa: E402
from twor_sim.view.scene import ArmDrawing  # noqa: E402

P = ArmParams(1.0, 8.0, 0.5, 1.5, g=9.81)


@pytest.fixture
def server():
    s = serving.serve("127.0.0.1", 0)
    yield s
    serving.stop(s)


def _about_z(handle_wxyz, angle):
    """The frame's rotation is ``angle`` about +z (the same rotation: q or -q)."""
    w, x, y, z = (float(v) for v in handle_wxyz)
    want = (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))
    return min(max(abs(a - b) for a, b in zip((w, x, y, z), want)),
               max(abs(a + b) for a, b in zip((w, x, y, z), want))) < 1e-12


def test_the_arm_is_drawn_where_the_closed_form_puts_it(server):
    """z_elbow = L1 e^{iθ1}, z_tip = z_elbow + L2 e^{i(θ1+θ2)}; link 1 turned by θ1, link 2 by
    θ1 + θ2 about the elbow; sphere volumes in proportion to the masses."""
    arm = ArmDrawing(server, P)
    for q in ((0.0, 0.0), (0.6, 0.9), (-2.5, 3.0)):
        arm.draw(q)
        elbow = P.l1 * cmath.exp(1j * q[0])
        tip = elbow + P.l2 * cmath.exp(1j * (q[0] + q[1]))
        for handle, z in zip(arm.masses, (elbow, tip)):
            assert handle.position.tolist() == pytest.approx([z.real, z.imag, 0.0], abs=1e-12)
        assert arm.links[1].position.tolist() == pytest.approx([elbow.real, elbow.imag, 0.0], abs=1e-12)
        assert _about_z(arm.links[0].wxyz, q[0]) and _about_z(arm.links[1].wxyz, q[0] + q[1])
    r1, r2 = (h.radius for h in arm.masses)
    assert (r2 / r1) ** 3 == pytest.approx(P.m2 / P.m1)


def test_a_changed_model_is_drawn_with_its_own_lengths(server):
    arm = ArmDrawing(server, P)
    arm.rebuild(ArmParams(1.0, 1.0, 2.0, 0.5, g=9.81))
    arm.draw((math.pi / 2, -math.pi / 2))
    assert arm.masses[1].position.tolist() == pytest.approx([0.5, 2.0, 0.0], abs=1e-12)


class _Controls:
    def __init__(self):
        self.calls = []

    def __getattr__(self, name):
        return lambda *args: self.calls.append((name, *args))


def test_remote_settings_are_shown_where_they_fit(server):
    """Sliders clamped to [-π, π], pairs shown as pairs; a value of the wrong shape, or none
    (a controller without that parameter), leaves the field alone. Nothing is sent."""
    controls = _Controls()
    page = Page(server, P, controls, enqueue=lambda action: action())
    fields = page.fields
    page.show_setting("target_positions", [4.0, -0.5])
    assert [s.value for s in fields["target_positions"]] == [pytest.approx(math.pi), -0.5]
    page.show_setting("target_positions", [])  # no target: the sliders stay
    page.show_setting("target_positions", None)
    assert [s.value for s in fields["target_positions"]] == [pytest.approx(math.pi), -0.5]
    page.show_setting("kp", [20, 5.5])
    page.show_setting("kd", None)
    page.show_setting("real_time_factor", 2.0)
    page.show_setting("real_time_factor", math.nan)
    assert tuple(fields["kp"].value) == (20.0, 5.5) and tuple(fields["kd"].value) == (0.0, 0.0)
    assert fields["real_time_factor"].value == 2.0
    assert controls.calls == []  # set from here: no client, so nothing goes to the remote nodes


def test_an_address_of_another_machine_is_refused_naming_host():
    # TEST-NET-1 (RFC 5737): never this machine's; binding sends nothing.
    with pytest.raises(InvalidValue) as e:
        serving.check_bindable("192.0.2.1")
    assert e.value.field == "host" and "must be an address of this machine" in e.value.problem


def _world(handle_points, frame_wxyz=None):
    """Segment end points (complex) in the world: ``frame_wxyz`` the rotation about +z of the
    parent frame at the base (link 1's), None for none."""
    pts = [complex(p[0], p[1]) for seg in handle_points for p in seg]
    if frame_wxyz is None:
        return pts
    w, _, _, z = (float(v) for v in frame_wxyz)
    return [p * cmath.exp(2j * math.atan2(z, w)) for p in pts]


def test_joint_stops_are_marks_on_each_joints_arc(server):
    """Each finite stop is a radial tick at its angle: joint 1's about the base at θ = lo1,
    hi1; joint 2's about the elbow at θ1 + lo2 (θ2 is measured from link 1), so it turns
    with link 1. An infinite limit draws no tick; none finite, nothing."""
    from twor_sim.view.scene import STOP_RADIUS

    arm = ArmDrawing(server, P)
    arm.draw_stops([-1.0, 2.0, -math.inf, 0.5])
    rho = STOP_RADIUS * (P.l1 + P.l2)
    ticks = {h.name: h for h in arm._stops if h.name.endswith("ticks")}
    assert set(ticks) == {"/arm/stops1/ticks", "/arm/link1/stops2/ticks"}
    got1 = _world(ticks["/arm/stops1/ticks"].points)
    want1 = [k * rho * cmath.exp(1j * a) for a in (-1.0, 2.0) for k in (0.6, 1.4)]
    assert max(abs(a - b) for a, b in zip(got1, want1)) < 1e-6
    for q in ((0.0, 0.0), (0.7, -0.2), (-2.0, 1.0)):
        arm.draw(q)
        got2 = _world(ticks["/arm/link1/stops2/ticks"].points, arm.links[0].wxyz)
        elbow = P.l1 * cmath.exp(1j * q[0])
        want2 = [elbow + k * rho * cmath.exp(1j * (q[0] + 0.5)) for k in (0.6, 1.4)]
        assert max(abs(a - b) for a, b in zip(got2, want2)) < 1e-6
    arm.draw_stops([-math.inf, math.inf] * 2)
    assert arm._stops == []


def test_stops_and_the_measured_ghost_on_the_page(server):
    """position_limits from the simulator draws the stops (a wrong shape or None: not);
    with noise the measured pose is a ghost under its legend, hidden again without."""
    page = Page(server, P, _Controls(), enqueue=lambda action: action())
    page.show_setting("position_limits", None)
    page.show_setting("position_limits", [0.0, 1.0])
    assert page.arm.limits is None
    page.show_setting("position_limits", [-1.0, 1.0, -2.0, 2.0])
    assert page.arm.limits == (-1.0, 1.0, -2.0, 2.0)
    assert not page.noise_legend_shown and page.measured is None
    page.draw_measured((0.3, 0.4))
    tip = P.l1 * cmath.exp(0.3j) + P.l2 * cmath.exp(0.7j)
    assert page.measured.masses[1].position.tolist() == pytest.approx([tip.real, tip.imag, 0.0], abs=1e-12)
    assert page.noise_legend_shown and page.measured.masses[0].visible
    page.hide_measured()
    assert not page.noise_legend_shown and not page.measured.masses[0].visible
