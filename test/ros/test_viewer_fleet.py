"""The viewer's page for a fleet: the arms found from the ROS graph (a FleetNode of 3 arms
in-process, /arm0 ... /arm2, each held at a pose of its own), a grid of small arms, the
selected one large; selecting an arm switches the plots (the history) and the controls.
In a browser: every arm drawn where forward kinematics puts it.

The nodes share one context, spun by the kit's Spinner in a background thread; the arms
run in lockstep (so a loaded machine cannot starve the loop)."""

import cmath
import math
from pathlib import Path

import pytest

from conftest import wait_until

pytest.importorskip("viser")
pytestmark = pytest.mark.ros

POSES = {"/arm0": (0.6, 0.9), "/arm1": (-0.7, 1.3), "/arm2": (1.8, -0.9)}


class ViewedFleet:
    def __init__(self, tmp_path):
        import rclpy
        from rclpy.parameter import Parameter

        from twor_sim.ros.fleet_node import FleetNode
        from twor_sim.ros.viewer_node import ViewerNode
        from twor_sim.testing.spinner import Spinner

        lines = []
        for ns, q in POSES.items():
            lines += [f"{ns}/simulator:", "  ros__parameters:", f"    initial_positions: {list(q)}",
                      "    lockstep: true", "    lockstep_timeout: 0.0"]
        params = Path(tmp_path) / "fleet.yaml"
        params.write_text("\n".join(lines) + "\n")
        self.context = rclpy.Context()
        rclpy.init(args=["--ros-args", "--params-file", str(params)], context=self.context)
        self.spinner = Spinner(self.context)
        self.fleet = FleetNode(context=self.context, parameter_overrides=[Parameter("arms", value=3)])
        for n in (self.fleet, *self.fleet.nodes):
            self.spinner.add_node(n)
        self.viewer = ViewerNode(context=self.context, parameter_overrides=[Parameter("port", value=0)])
        self.spinner.add_node(self.viewer)
        self.spinner.start()

    def close(self):
        import rclpy

        self.fleet.stop()
        errors = self.spinner.close()
        if self.context.ok():
            rclpy.shutdown(context=self.context)
        assert not errors, errors


@pytest.fixture
def fleet(tmp_path, ros_context):  # ros_context: claims this test's ROS_DOMAIN_ID
    f = ViewedFleet(tmp_path)
    yield f
    f.close()


def _history_at(viewer, q, tol=1e-6):
    h = viewer.history
    if len(h) < 3:
        return False
    return max(abs(a - b) for row in h.positions().tolist() for a, b in zip(row, q)) < tol


def test_the_viewer_finds_every_arm_and_selecting_one_switches_the_plots(fleet):
    v = fleet.viewer
    wait_until(lambda: v.fleet.arms == list(POSES), 60.0, "the three arms found from the graph")
    wait_until(lambda: v.fleet.selected == "/arm0" and _history_at(v, POSES["/arm0"]), 30.0,
               "/arm0 selected, its samples plotted")
    assert v.controller_kind == "gravity_compensation"
    v._actions.put(lambda: v.fleet.select("/arm2"))
    wait_until(lambda: v.fleet.selected == "/arm2" and _history_at(v, POSES["/arm2"]), 30.0,
               "/arm2 selected: only its samples plotted")
    grid = v.fleet.grid
    assert list(grid.arms) == list(POSES) and grid.dropdown.value == "/arm2"


# ------------------------------------------------------------------------- in a browser

@pytest.mark.slow
def test_every_arm_of_the_fleet_is_drawn_where_forward_kinematics_says(fleet, tmp_path):
    from PIL import Image
    from test_viewer_node import CHROMIUM, CHROMIUM_ARGS, PAGE_TIMEOUT, VIEWPORT, _bluish, _patch, _reddish

    from twor_sim.view.fleet import FLEET_CENTRE, FLEET_REACH, grid_cells
    from twor_sim.view.history import CAMERA_FOV, camera_distance

    if not Path(CHROMIUM).is_file():
        pytest.skip(f"{CHROMIUM} is not installed")
    sync_api = pytest.importorskip("playwright.sync_api")
    v = fleet.viewer
    wait_until(lambda: v.fleet.arms == list(POSES) and v.fleet.selected == "/arm0", 60.0,
               "the fleet on the page")

    def pixels(box, q, lengths, base):
        """Closed form z = base + L1 e^{iθ1} (+ L2 e^{i(θ1+θ2)}), pinhole projection of the
        fleet's camera (on FLEET_CENTRE·R, seeing a reach of FLEET_REACH·R)."""
        l1, l2 = lengths
        elbow = base + l1 * cmath.exp(1j * q[0])
        tip = elbow + l2 * cmath.exp(1j * (q[0] + q[1]))
        scale = (box["height"] / 2) / (camera_distance(FLEET_REACH * 2.0) * math.tan(CAMERA_FOV / 2))
        cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        return [(cx + (z.real - FLEET_CENTRE * 2.0) * scale, cy - z.imag * scale) for z in (elbow, tip)]

    centres, side = grid_cells(3, 2.0)
    small = 0.4 * side / 2.0  # SMALL_SCALE: a small arm's links
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport=VIEWPORT, device_scale_factor=1)
        page = context.new_page()
        page.set_default_timeout(PAGE_TIMEOUT)
        try:
            page.goto(v.url)
            page.get_by_text("Connected").wait_for(timeout=PAGE_TIMEOUT)
            box = page.locator("canvas").first.bounding_box()
            shot = tmp_path / "fleet.png"

            def drawn(selected):
                page.screenshot(path=str(shot))
                image = Image.open(shot).convert("RGB")
                ok = []
                for ns, c in zip(POSES, centres):
                    e, t = pixels(box, POSES[ns], (small, small), complex(*c))
                    ok.append(sum(map(_reddish, _patch(image, e, r=1))) >= 5
                              and sum(map(_bluish, _patch(image, t, r=1))) >= 5)
                e, t = pixels(box, POSES[selected], (1.0, 1.0), 0j)
                ok.append(sum(map(_reddish, _patch(image, e))) >= 40
                          and sum(map(_bluish, _patch(image, t))) >= 40)
                return all(ok)
            wait_until(lambda: drawn("/arm0"), 60.0,
                       "every arm, and /arm0 large, where forward kinematics says", poll=lambda: None)
            page.get_by_role("combobox", name="arm", exact=True).click()
            page.get_by_role("option", name="/arm1").click()
            wait_until(lambda: v.fleet.selected == "/arm1" and _history_at(v, POSES["/arm1"]), 30.0,
                       "/arm1 selected from the page: its plots")
            wait_until(lambda: drawn("/arm1"), 60.0, "/arm1 drawn large", poll=lambda: None)
        except BaseException:
            page.screenshot(path=str(tmp_path / "failure.png"))
            raise
        finally:
            context.close()
