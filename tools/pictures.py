"""Regenerate the docs' pictures (``make pictures``): docs/release.png, a figure of a
release (``python -m twor_sim --plot``), and docs/viewer.png, a screenshot of the browser
view while the arm moves to a target.

The screenshot runs simulator + gravity_compensation + viewer in this process (loopback,
the ROS_DOMAIN_ID of the environment) and photographs the page with Debian's chromium
through Playwright (no browser is downloaded). Both images are optimised PNGs,
under 300 KB.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
                 "--enable-unsafe-swiftshader", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
MAX_BYTES = 300_000


def _small_png(path: Path) -> None:
    """Re-save optimised; as a 256-colour palette PNG only if still over MAX_BYTES."""
    from PIL import Image

    image = Image.open(path).convert("RGB")
    image.save(path, optimize=True)
    if path.stat().st_size > MAX_BYTES:
        image.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)
    size = path.stat().st_size
    print(f"{path.relative_to(REPO)}: {image.size[0]}x{image.size[1]}, {size / 1000:.0f} kB")
    if size > MAX_BYTES:
        raise SystemExit(f"{path} is {size} bytes, over {MAX_BYTES}")


def release_figure() -> None:
    out = DOCS / "release.png"
    subprocess.run([sys.executable, "-m", "twor_sim", "--pose", "0.3", "-0.5", "--duration", "3",
                    "--every", "3", "--plot", str(out)], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    _small_png(out)


def viewer_screenshot() -> None:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from playwright.sync_api import sync_playwright
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from twor_sim.ros.gravity_compensation_node import GravityCompensationNode
    from twor_sim.ros.simulator_node import SimulatorNode
    from twor_sim.ros.viewer_node import ViewerNode

    rclpy.init()
    nodes = [SimulatorNode(parameter_overrides=[Parameter("initial_positions", value=[0.3, -0.5]),
                                                Parameter("wait_for_command", value=True)]),
             GravityCompensationNode(), ViewerNode(parameter_overrides=[Parameter("port", value=0)])]
    executor = SingleThreadedExecutor()
    for n in nodes:
        executor.add_node(n)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        with sync_playwright() as pw, tempfile.TemporaryDirectory() as profile:
            browser = pw.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": 1200, "height": 760}, device_scale_factor=1)
            page = browser.new_page()
            page.goto(nodes[2].url)
            page.get_by_text("Connected").wait_for(timeout=60_000)
            page.get_by_text("t = ").first.wait_for(timeout=60_000)
            notice = page.locator(".mantine-Notification-closeButton")  # "software rendering detected"
            if notice.count():
                notice.first.click()
            # Gains and a target typed into the page, as a user would: the arm swings over.
            for label, values in (("kp (N·m/rad)", ("30", "30")), ("kd (N·m·s/rad)", ("6", "6")),
                                  ("θ1* (rad)", ("2.2",)), ("θ2* (rad)", ("1.2",))):
                row = page.locator(f"xpath=//label[normalize-space()='{label}']"
                                   "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
                for field, value in zip(row.locator("input[type=text]").all(), values):
                    field.fill(value)
                    field.press("Enter")
            time.sleep(4.0)  # let the arm swing and the plots fill: a picture, not a test
            page.screenshot(path=str(DOCS / "viewer.png"))
            browser.close()
    finally:
        stop.set()
        spinner.join(5.0)
        for n in reversed(nodes):
            n.destroy_node()
        rclpy.try_shutdown()
    _small_png(DOCS / "viewer.png")


def main() -> int:
    DOCS.mkdir(exist_ok=True)
    release_figure()
    if not Path(CHROMIUM).is_file():
        print(f"{CHROMIUM} is not installed (apt-get install chromium): docs/viewer.png not regenerated")
        return 1
    viewer_screenshot()
    return 0


if __name__ == "__main__":
    sys.exit(main())
