"""The viewer node: its parameters and process life without a browser, then the page in a
real browser (Debian's chromium driven by Playwright through ``executable_path``; nothing
downloaded): it connects, draws the arm where forward kinematics says, and its controls
act on the simulator and the controller through ROS.

The nodes are built in the test on its own context (simulator, gravity_compensation,
viewer, and a probe node that records joint_states), spun by one executor in a
background thread while the test drives the page. Screenshots go to pytest's tmp_path.
"""

import cmath
import math
import os
import re
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from conftest import REPO, stop_cleanly, wait_until

pytest.importorskip("viser")
pytestmark = pytest.mark.ros

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
VIEWPORT = {"width": 1000, "height": 700}  # small: the browser renders in software
PAGE_TIMEOUT = 60_000  # ms: hang guards for the page (the browser renders in software on a shared machine)
POSE = (0.6, 0.9)  # initial_positions: both masses in the upper right, clear of the page's overlays


# --------------------------------------------------------------------- without a browser

def test_invalid_parameters_are_refused_with_the_parameter_named(ros_context):
    from rclpy.parameter import Parameter

    from twor_sim.ros.params.binding import ConfigurationError
    from twor_sim.ros.viewer_node import ViewerNode

    for name, value, words in (("port", 70000, "parameter 'port' must be an integer between 0 and 65535"),
                               ("history", 0.0, "parameter 'history' must be finite and between 0.1"),
                               ("host", "", "parameter 'host' must be a non-empty string"),
                               # TEST-NET-1 (RFC 5737): never this machine's; binding sends nothing
                               ("host", "192.0.2.1", "parameter 'host' must be an address of this machine")):
        with pytest.raises(ConfigurationError, match=words.replace("(", r"\(")):
            ViewerNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_run_time_changes_are_checked(ros_context):
    from rclpy.parameter import Parameter

    from twor_sim.ros.viewer_node import ViewerNode

    node = ViewerNode(context=ros_context, parameter_overrides=[Parameter("port", value=0)])
    try:
        r = node.set_parameters([Parameter("port", value=9000)])[0]
        assert not r.successful and "parameter 'port' is fixed after start-up" in r.reason
        r = node.set_parameters([Parameter("history", value=-1.0)])[0]
        assert not r.successful and "parameter 'history'" in r.reason
        assert node.set_parameters([Parameter("history", value=3.0)])[0].successful
        assert node.config.history == 3.0
    finally:
        node.destroy_node()


def test_bad_joint_states_are_rejected_and_diagnostics_reach_the_status_line(ros_context, executor):
    """A JointState missing a joint is rejected (the node keeps running); a good one is
    drawn; the simulator's /diagnostics status (when diagnostic_msgs is installed) shows
    in the status line, its message and key/values."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from conftest import spin_until
    from twor_sim.ros.viewer_node import ViewerNode

    viewer = ViewerNode(context=ros_context, parameter_overrides=[Parameter("port", value=0)])
    probe = Node("probe", context=ros_context)
    executor.add_node(viewer)
    executor.add_node(probe)
    js = probe.create_publisher(JointState, "joint_states", 10)
    spin_until(executor, lambda: js.get_subscription_count() > 0,
               what="the viewer's joint_states subscription")
    bad = JointState(name=["joint1"], position=[0.1], velocity=[0.0], effort=[0.0])
    good = JointState(name=["joint2", "joint1"], position=[0.2, 0.1], velocity=[0.0, 0.0], effort=[1.0, 2.0])
    js.publish(bad)
    js.publish(good)
    spin_until(executor, lambda: len(viewer.history) == 1, what="the good sample")
    assert viewer.history.positions().tolist() == [[0.1, 0.2]]  # matched by name
    assert viewer.history.efforts().tolist() == [[2.0, 1.0]]
    spin_until(executor, lambda: viewer.status.startswith("t = 0.00 s"), what="the status line")

    diagnostic_msgs = pytest.importorskip("diagnostic_msgs.msg")
    pub = probe.create_publisher(diagnostic_msgs.DiagnosticArray, "/diagnostics", 10)
    spin_until(executor, lambda: pub.get_subscription_count() > 0,
               what="the viewer's /diagnostics subscription")
    status = diagnostic_msgs.DiagnosticStatus(name="simulator", message="paused", hardware_id="twor_sim",
                                              values=[diagnostic_msgs.KeyValue(key="command status",
                                                                               value="held")])
    other = diagnostic_msgs.DiagnosticStatus(name="somebody_else", message="fine")
    pub.publish(diagnostic_msgs.DiagnosticArray(status=[other, status]))
    spin_until(executor, lambda: "paused · command status: held" in viewer.status, what="diagnostics shown")
    assert "fine" not in viewer.status


def test_computed_torques_desired_pose_is_taken_and_the_status_is_a_table(ros_context, executor):
    """With controller_node_name a computed_torque node, its ~/desired θ_d (joints by name)
    is what the page draws beside θ; a bad one is rejected; the status table shows the
    simulator's state and command status on rows of their own."""
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from conftest import spin_until
    from twor_sim.ros.viewer_node import ViewerNode

    viewer = ViewerNode(context=ros_context, namespace="/ct", parameter_overrides=[
        Parameter("port", value=0), Parameter("controller_node_name", value="/ct/computed_torque")])
    probe = Node("probe", context=ros_context)
    executor.add_node(viewer)
    executor.add_node(probe)
    desired = probe.create_publisher(JointState, "/ct/computed_torque/desired", 10)
    spin_until(executor, lambda: desired.get_subscription_count() > 0,
               what="the viewer's ~/desired subscription")
    assert viewer.inputs.desired is None
    desired.publish(JointState(name=["joint1"], position=[0.4], velocity=[0.0]))  # a joint missing
    desired.publish(JointState(name=["joint2", "joint1"], position=[-0.3, 0.9], velocity=[0.0, 0.0]))
    spin_until(executor, lambda: viewer.inputs.desired is not None, what="θ_d taken")
    assert tuple(viewer.inputs.desired) == (0.9, -0.3)
    assert viewer.status_table.splitlines()[2] == "| state | waiting for joint_states |"


STOPS = [-1.0, 1.2, -0.5, 1.5]  # position_limits around POSE (rad)


def test_the_simulators_stops_are_read_and_noise_draws_the_truth_beside_the_measurement(ros_context):
    """The viewer reads the simulator's position_limits (drawn as stops) and, while noise
    is on, takes ~/true_joint_states: the truth (the simulator's own state) for the arm,
    joint_states (differing by the noise) for the ghost. Without noise: neither."""
    a = ViewedArm(ros_context, sim_params={"position_limits": STOPS, "position_noise": [1e-2, 1e-2]})
    try:
        wait_until(lambda: a.viewer._page.arm.limits == tuple(STOPS), 30.0, "the stops read")
        wait_until(lambda: a.viewer.inputs.noisy, 30.0, "~/true_joint_states taken")
        truth, measured = a.viewer.inputs.truth[0], a.viewer.inputs.pose
        assert truth != measured and max(abs(x - y) for x, y in zip(truth, measured)) < 0.1
    finally:
        a.close()
    b = ViewedArm(ros_context)
    try:
        wait_until(lambda: b.viewer._page.arm.limits is not None and len(b.viewer.history) > 5, 30.0,
                   "the (infinite) stops read, and samples")
        assert not b.viewer.inputs.noisy and b.viewer._page.arm._stops == []  # ±inf: nothing drawn
    finally:
        b.close()


def _non_loopback_ipv4() -> str | None:
    """An IPv4 address of one of this machine's own interfaces other than loopback."""
    psutil = pytest.importorskip("psutil")
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family == socket.AF_INET and not a.address.startswith("127."):
                return a.address
    return None


def _connects(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2.0):
            return True
    except OSError:
        return False


def test_page_is_served_on_loopback_only_unless_host_is_set(ros_context):
    """Connecting to this machine's own non-loopback address (no other host is contacted)
    is refused by default, and accepted once ``host`` says every interface."""
    from rclpy.parameter import Parameter

    from twor_sim.ros.viewer_node import ViewerNode

    ip = _non_loopback_ipv4()
    if ip is None:
        pytest.skip("this machine has no non-loopback IPv4 address to check the binding against")
    node = ViewerNode(context=ros_context, parameter_overrides=[Parameter("port", value=0)])
    try:
        assert _connects("127.0.0.1", node.port)
        assert not _connects(ip, node.port), f"the page answers on {ip}, not only on loopback"
    finally:
        node.destroy_node()
    node = ViewerNode(context=ros_context, parameter_overrides=[Parameter("port", value=0),
                                                                Parameter("host", value="0.0.0.0")])
    try:
        assert _connects(ip, node.port), "host:=0.0.0.0 should serve every interface (control case)"
    finally:
        node.destroy_node()


def _serves_page(port: int) -> bool:
    import urllib.request

    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2.0) as r:
            return r.status == 200 and b"<html" in r.read(2000)
    except OSError:
        return False


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_process_exits_0_on_signal(sig, ros_context):
    """Started as a process, serving its page and subscribed (its last step of start-up),
    it exits 0 with no traceback on SIGINT and on SIGTERM."""
    _run_and_stop(sig, ros_context)


def _run_and_stop(sig, ros_context, while_running=lambda port: None):
    import signal

    from rclpy.node import Node

    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    probe = Node("probe", context=ros_context)
    cmd = [sys.executable, "-m", "twor_sim.ros.viewer_node", "--ros-args", "-p", f"port:={port}"]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        wait_until(lambda: proc.poll() is not None or (probe.count_subscribers("/joint_states") > 0
                                                       and _serves_page(port)), 30.0,
                   "the viewer process serving its page and subscribed")
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        while_running(port)
        out, err = stop_cleanly(proc, getattr(signal, sig), name="viewer_node")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        probe.destroy_node()
    assert f"the arm in the browser: http://127.0.0.1:{port}/" in err, (out, err)


# ------------------------------------------------------------------------- in a browser

@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Debian's chromium through Playwright (never a downloaded browser), fresh profile."""
    if not Path(CHROMIUM).is_file():
        pytest.skip(f"{CHROMIUM} is not installed (apt-get install chromium; .ci/run installs it)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=CHROMIUM, headless=True,
            args=CHROMIUM_ARGS, viewport=VIEWPORT, device_scale_factor=1)
        try:
            yield context
        finally:
            context.close()


class ViewedArm:
    """Simulator + gravity_compensation + viewer + a joint_states probe on one context, spun
    by the kit's :class:`~twor_sim.testing.spinner.Spinner` in a background thread. (Not the
    kit's ``Arm``: that one holds simulated time still between runs, and the page's
    controls need a simulator that runs on by itself.)"""

    def __init__(self, ros_context, sim_params=(), controller="gravity_compensation", **viewer_params):
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        from sensor_msgs.msg import JointState

        from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
        from twor_sim.ros.simulator_node import SimulatorNode
        from twor_sim.ros.viewer_node import ViewerNode
        from twor_sim.testing.spinner import Spinner

        def params(**values):
            return [Parameter(k, value=v) for k, v in values.items()]

        self.spinner = Spinner(ros_context)
        try:
            # Lockstep, waiting for ever: the closed loop is the exact sampled-data loop however
            # loaded the machine is (a browser rendering in software shares its two cores).
            self.sim = SimulatorNode(context=ros_context, parameter_overrides=params(
                initial_positions=list(POSE), lockstep=True, lockstep_timeout=0.0, **dict(sim_params)))
            self.spinner.add_node(self.sim)
            if controller == "computed_torque":
                from twor_sim.ros.computed_torque_node import ComputedTorqueNode

                self.controller = ComputedTorqueNode(context=ros_context)
                viewer_params.setdefault("controller_node_name", "computed_torque")
            else:
                self.controller = GravityCompensationNode(context=ros_context)
            self.spinner.add_node(self.controller)
            self.viewer = ViewerNode(context=ros_context, parameter_overrides=params(port=0, **viewer_params))
            self.spinner.add_node(self.viewer)
            self.probe = Node("probe", context=ros_context)
            self.spinner.add_node(self.probe)
        except BaseException:
            self.close()
            raise
        self.latest = None
        self.probe.create_subscription(JointState, "joint_states", self._on_js, 10)
        self.spinner.start()

    def _on_js(self, msg):
        self.latest = (tuple(msg.position), tuple(msg.velocity))

    def sim_time_ns(self) -> int:
        return self.sim.time_ns

    def close(self):
        errors = self.spinner.close()
        assert not errors, errors
        assert self.spinner.error is None, f"a callback raised: {self.spinner.error!r}"


@pytest.fixture
def arm(ros_context):
    a = ViewedArm(ros_context)
    yield a
    a.close()


@contextmanager
def opened(browser, arm, tmp_path):
    """The viewer's page, connected; every request it made is checked to stay on loopback."""
    page = browser.new_page()
    page.set_default_timeout(PAGE_TIMEOUT)
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    try:
        page.goto(arm.viewer.url)
        page.get_by_text("Connected").wait_for(timeout=PAGE_TIMEOUT)
        yield page
    except BaseException:
        page.screenshot(path=str(tmp_path / "failure.png"))
        raise
    finally:
        page.close()
    origin = arm.viewer.url.rstrip("/")
    off = [u for u in requests if not (u.startswith(origin) or u.startswith(("blob:", "data:")))]
    assert not off, f"the page fetched from elsewhere: {off}"


def _holds_for(predicate, seconds, what):
    """``predicate()`` stays true over a window of ``seconds`` (an observation, for what
    must *not* happen; nothing is awaited)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        assert predicate(), f"not {what}"
        time.sleep(0.02)


def _row_inputs(page, label):
    """The text inputs of the page's control labelled ``label``."""
    row = page.locator(f"xpath=//label[normalize-space()='{label}']"
                       "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    return row.locator("input[type=text]")


def _type(page, locator, text):
    locator.fill(text, timeout=PAGE_TIMEOUT)
    locator.press("Enter", timeout=PAGE_TIMEOUT)


def _expected_pixels(box, q, lengths):
    """Where the fixed face-on camera puts the two masses, from the closed form
    z = L1 e^{iθ1} (+ L2 e^{i(θ1+θ2)}) and a pinhole projection: the canvas centre is
    the base, ``scale`` pixels per metre (the camera at camera_distance on +z, vertical
    field of view CAMERA_FOV)."""
    from twor_sim.view.history import CAMERA_FOV, camera_distance

    l1, l2 = lengths
    elbow = l1 * cmath.exp(1j * q[0])
    tip = elbow + l2 * cmath.exp(1j * (q[0] + q[1]))
    scale = (box["height"] / 2) / (camera_distance(l1 + l2) * math.tan(CAMERA_FOV / 2))
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    return [(cx + z.real * scale, cy - z.imag * scale) for z in (elbow, tip)]


def _patch(image, xy, r=3):
    x, y = round(xy[0]), round(xy[1])
    return [image.getpixel((i, j)) for i in range(x - r, x + r + 1) for j in range(y - r, y + r + 1)]


def _reddish(p):
    return p[0] > 120 and p[1] < 90 and p[2] < 90


def _bluish(p):
    return p[2] > 120 and p[0] < 90 and p[1] < 130


def _red_hue(p):
    """A pixel of a thin antialiased red line (paler than a mass: a 1-px plot line)."""
    return p[0] - max(p[1], p[2]) >= 40


def _blue_hue(p):
    return p[2] - max(p[0], p[1]) >= 40


@pytest.mark.slow
def test_page_connects_and_draws_the_arm_where_forward_kinematics_says(browser, arm, tmp_path):
    from PIL import Image

    with opened(browser, arm, tmp_path) as page:
        # the status table's simulated time: samples arrive
        page.get_by_role("cell", name=re.compile(r"^\d+\.\d\d s$")).first.wait_for(timeout=PAGE_TIMEOUT)
        box = page.locator("canvas").first.bounding_box()
        elbow, tip = _expected_pixels(box, POSE, (1.0, 1.0))
        mirror_elbow, mirror_tip = _expected_pixels(box, (-POSE[0], -POSE[1]), (1.0, 1.0))
        shot = tmp_path / "arm.png"

        def drawn():
            page.screenshot(path=str(shot))
            image = Image.open(shot).convert("RGB")
            red, blue = sum(map(_reddish, _patch(image, elbow))), sum(map(_bluish, _patch(image, tip)))
            return red >= 40 and blue >= 40  # of the 49 pixels around each
        wait_until(drawn, 30.0, "the masses drawn where forward kinematics puts them", poll=lambda: None)
        image = Image.open(shot).convert("RGB")
        assert not any(map(_reddish, _patch(image, mirror_elbow))), "red where the elbow is not"
        assert not any(map(_bluish, _patch(image, mirror_tip))), "blue where the end effector is not"
        assert page.get_by_text("θ (rad)").count() and page.get_by_text("total energy").count()
        # The applied-τ plot draws both joints' lines (red τ1 = G1 ≈ 17 N·m, blue τ2 ≈ 0.7 N·m).
        plot = page.locator("xpath=//div[contains(@class, 'u-title') and normalize-space()='applied τ (N·m)']"
                            "/following::canvas[1]")

        def lines_drawn():
            plot.screenshot(path=str(tmp_path / "tau_plot.png"))
            pixels = list(Image.open(tmp_path / "tau_plot.png").convert("RGB").getdata())
            return sum(map(_red_hue, pixels)) >= 50 and sum(map(_blue_hue, pixels)) >= 50
        wait_until(lambda: lines_drawn(), 30.0, "the applied-torque plot's two lines", poll=lambda: None)


@pytest.mark.slow
def test_target_slider_sets_the_controllers_target_and_the_arm_settles_there(browser, arm, tmp_path):
    target = (0.2, -0.4)
    with opened(browser, arm, tmp_path) as page:
        wait_until(lambda: arm.viewer.fleet.controls.synced, 30.0,
                   "the page to read the controller's settings")
        kp, kd = _row_inputs(page, "kp (N·m/rad)"), _row_inputs(page, "kd (N·m·s/rad)")
        for j in (0, 1):
            _type(page, kp.nth(j), "40")
            _type(page, kd.nth(j), "12")
        cfg = arm.controller
        wait_until(lambda: cfg.config.kp == (40.0, 40.0) and cfg.config.kd == (12.0, 12.0), 20.0,
                   "kp and kd set from the page")
        for j, value in enumerate(target):
            _type(page, _row_inputs(page, f"θ{j + 1}* (rad)").first, str(value))
        wait_until(lambda: arm.controller.config.target_positions == target, 20.0,
                   "target_positions set from the page")

        def settled():
            q, dq = arm.latest
            return max(abs(q[0] - target[0]), abs(q[1] - target[1])) < 2e-3 and max(map(abs, dq)) < 1e-2
        wait_until(settled, 60.0, f"the arm to settle at {target}")
        page.screenshot(path=str(tmp_path / "settled.png"))


@pytest.mark.slow
def test_push_reset_and_pause_act(browser, arm, tmp_path):
    with opened(browser, arm, tmp_path) as page:
        wait_until(lambda: arm.latest is not None, 20.0, "joint_states")
        page.get_by_role("button", name="τ1 +").click()
        wait_until(lambda: abs(arm.latest[0][0] - POSE[0]) > 0.05, 20.0, "the push to move the arm")
        wait_until(lambda: not arm.viewer.fleet.controls.pushing, 20.0,
                   "the push's closing zero feed-forward")
        page.get_by_role("button", name="Reset").click()
        page.get_by_text("reset: state reset").wait_for(timeout=PAGE_TIMEOUT)
        wait_until(lambda: max(abs(a - b) for a, b in zip(arm.latest[0], POSE)) < 1e-9, 20.0,
                   "the arm back at its initial pose")

        page.get_by_label("Paused").check()
        # the answer line, and the status table's state row (the simulator's /diagnostics)
        page.get_by_role("paragraph").filter(has_text=re.compile(r"^paused$")).wait_for(timeout=PAGE_TIMEOUT)
        page.get_by_role("cell", name="paused", exact=True).wait_for(timeout=PAGE_TIMEOUT)
        before = arm.sim_time_ns()
        _holds_for(lambda: arm.sim_time_ns() == before, 0.5, "simulated time frozen while paused")
        page.get_by_label("Paused").uncheck()
        page.get_by_text("resumed", exact=True).wait_for(timeout=PAGE_TIMEOUT)
        wait_until(lambda: arm.sim_time_ns() > before + 100_000_000, 20.0, "the simulation running again")


@pytest.mark.slow
def test_a_refused_parameter_shows_its_reason_and_an_accepted_one_acts(browser, arm, tmp_path):
    with opened(browser, arm, tmp_path) as page:
        wait_until(lambda: arm.viewer.fleet.controls.synced, 30.0,
                   "the page to read the controller's settings")
        _type(page, _row_inputs(page, "kp (N·m/rad)").first, "-1")
        page.get_by_text("parameter 'kp' must be").wait_for(timeout=PAGE_TIMEOUT)
        assert arm.controller.config.kp == (0.0, 0.0)
        page.screenshot(path=str(tmp_path / "refused.png"))
        # The refused field shows the value in force again; an accepted change takes effect.
        wait_until(lambda: _row_inputs(page, "kp (N·m/rad)").first.input_value() == "0", 30.0,
                   "the kp field back to the controller's value")
        _type(page, _row_inputs(page, "real-time factor (0: as fast as possible)").first, "2")
        wait_until(lambda: arm.sim.get_parameter("real_time_factor").value == 2.0, 30.0,
                   "the simulator's real_time_factor set from the page")



@pytest.mark.slow
def test_process_exits_0_on_sigterm_with_a_page_open(browser, ros_context):
    pages = []

    def open_page(port):
        page = browser.new_page()
        pages.append(page)
        page.goto(f"http://127.0.0.1:{port}/")
        page.get_by_text("Connected").wait_for(timeout=PAGE_TIMEOUT)
    try:
        _run_and_stop("SIGTERM", ros_context, open_page)
    finally:
        for page in pages:
            page.close()


def _magenta(p):
    return p[0] > 140 and p[1] < 90 and p[2] > 110


@pytest.mark.slow
def test_a_joint_stop_is_drawn_on_its_arc_and_noise_shows_its_legend(browser, ros_context, tmp_path):
    """Joint 1's stops (lo1, hi1) are marks at their angles about the base, where the
    closed form puts them (a mark's middle at STOP_RADIUS · reach); with noise on, the
    page's legend says which arm is the truth."""
    from PIL import Image

    from twor_sim.view.scene import STOP_RADIUS

    a = ViewedArm(ros_context, sim_params={"position_limits": STOPS, "position_noise": [1e-3, 1e-3]})
    try:
        with opened(browser, a, tmp_path) as page:
            page.get_by_text("sensor noise on").wait_for(timeout=PAGE_TIMEOUT)
            box = page.locator("canvas").first.bounding_box()
            rho = STOP_RADIUS * 2.0
            # a point at radius rho and angle x: the elbow of an arm of the same reach (2 m) with
            # l1 = rho, at θ1 = x
            marks = [_expected_pixels(box, (x, 0.0), (rho, 2.0 - rho))[0] for x in STOPS[:2]]
            nowhere = _expected_pixels(box, (STOPS[0] + math.pi, 0.0), (rho, 2.0 - rho))[0]
            shot = tmp_path / "stops.png"

            def drawn():
                page.screenshot(path=str(shot))
                image = Image.open(shot).convert("RGB")
                return all(sum(map(_magenta, _patch(image, xy, r=1))) >= 3 for xy in marks)
            wait_until(drawn, 30.0, "joint 1's stops drawn where the closed form puts them",
                       poll=lambda: None)
            assert not any(map(_magenta, _patch(Image.open(shot).convert("RGB"), nowhere, r=1)))
    finally:
        a.close()


def _faint_red(p):  # the desired arm's m1: red in hue (faint over the page, dark over its link)
    return p[0] > p[1] + 40 and p[0] > p[2] + 40


def _faint_blue(p):  # the desired arm's m2
    return p[2] > p[0] + 40 and p[2] > p[1] + 30


@pytest.mark.slow
def test_computed_torque_has_its_own_controls_its_move_moves_the_arm_and_its_desired_pose_is_drawn(
        browser, ros_context, tmp_path):
    """With computed_torque as the controller the page shows its gains (1/s², 1/s) and a
    move, not the θ* sliders; the move (a JointTrajectory) brings the arm to the goal
    (joint_states); a goal past joint 1's stop leaves the arm at the stop while θ_d, drawn
    as a faint arm, is where forward kinematics puts the goal; θ is plotted with θ_d."""
    from PIL import Image

    a = ViewedArm(ros_context, sim_params={"position_limits": STOPS}, controller="computed_torque")
    try:
        with opened(browser, a, tmp_path) as page:
            wait_until(lambda: a.viewer.controller_kind == "computed_torque", 30.0, "computed torque found")
            page.get_by_text("Move to the goal").wait_for(timeout=PAGE_TIMEOUT)
            assert page.get_by_text("kp (1/s²)").is_visible() and page.get_by_text("kd (1/s)").is_visible()
            assert not page.get_by_text("θ1* (rad)").is_visible()
            page.get_by_text("θ and θ_d (rad)").wait_for(timeout=PAGE_TIMEOUT)

            def move(goal):
                for j, value in enumerate(goal):
                    _type(page, _row_inputs(page, f"goal θ{j + 1} (rad)").first, str(value))
                page.get_by_role("button", name="Move to the goal").click()
            goal = (0.2, 0.4)
            move(goal)

            def at(q_goal, tol):
                q, dq = a.latest
                return max(abs(x - y) for x, y in zip(q, q_goal)) < tol and max(map(abs, dq)) < 1e-2
            wait_until(lambda: at(goal, 2e-3), 60.0, f"the arm moved to {goal} (joint_states)")
            beyond = (-1.6, 0.9)  # θ1 past the stop lo1 = -1.0: the arm stays at the stop
            move(beyond)
            wait_until(lambda: a.viewer.inputs.desired is not None
                       and abs(a.viewer.inputs.desired[0] - beyond[0]) < 1e-9, 60.0, "θ_d at the goal")
            # pressed against the stop (its spring's give: the clamped command over k), far from θ_d
            wait_until(lambda: abs(a.latest[0][0] - STOPS[0]) < 0.05, 60.0, "the arm at joint 1's stop")
            box = page.locator("canvas").first.bounding_box()
            elbow, tip = _expected_pixels(box, beyond, (1.0, 1.0))
            shot = tmp_path / "desired.png"

            def drawn():
                page.screenshot(path=str(shot))
                image = Image.open(shot).convert("RGB")
                return (sum(map(_faint_red, _patch(image, elbow))) >= 35
                        and sum(map(_faint_blue, _patch(image, tip))) >= 35)
            wait_until(drawn, 30.0, "θ_d drawn where forward kinematics puts it", poll=lambda: None)
            mirror = _expected_pixels(box, (beyond[0] + math.pi, beyond[1]), (1.0, 1.0))[0]
            assert not any(map(_faint_red, _patch(Image.open(shot).convert("RGB"), mirror)))
    finally:
        a.close()
