"""Bench (not a test): what the discovery profile costs (docs/networking.md, "The late match").

    sudo python -m bench.discovery_cost [--participants 8] [--seconds 30] [--modes profile,none]

Per mode, on a ROS domain of its own (DDS on loopback): ``--participants`` idle rclpy
processes (one node, one ``/joint_states`` subscription each), left 10 s to meet; then over
``--seconds`` s: the RTPS datagrams of the domain's ports on every interface (AF_PACKET: root;
loopback counted once per datagram; any off loopback or to a multicast group is reported,
which LOCALHOST must never send) and the CPU time (user + system, /proc) of all of them.
Modes: ``profile`` (twor_sim.discovery: 0.5 s announcements), ``none`` (Fast DDS's 3 s).
"""

from __future__ import annotations

import argparse
import collections
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from twor_sim import discovery  # noqa: E402
from twor_sim.testing.domain import claim_domain_id  # noqa: E402

IDLE = r"""
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
rclpy.init()
node = Node("idle")
node.create_subscription(JointState, "/joint_states", lambda m: None, 10)
print("ready", flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def _cpu_s(pids) -> float:
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        total += int(fields[11]) + int(fields[12])  # utime, stime
    return total / tick


def _count(domain: int, seconds: float) -> tuple[collections.Counter, bool]:
    """Datagrams per (interface, destination) to or from the domain's ports; (empty, False)
    without root."""
    lo_port, hi_port = 7400 + 250 * domain, 7400 + 250 * domain + 249
    count: collections.Counter = collections.Counter()
    try:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(0x0003))
    except PermissionError:
        time.sleep(seconds)
        return count, False
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    s.settimeout(0.2)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            pkt, addr = s.recvfrom(65535)
        except TimeoutError:
            continue
        if addr[0] == "lo" and addr[2] == socket.PACKET_OUTGOING:
            continue  # loopback shows each datagram twice
        if addr[1] == 0x0800 and pkt[23] == 17:
            ihl = (pkt[14] & 0xF) * 4
            ports = struct.unpack(">HH", pkt[14 + ihl:18 + ihl])
            dst = socket.inet_ntoa(pkt[30:34])
        elif addr[1] == 0x86DD and pkt[20] == 17:
            ports = struct.unpack(">HH", pkt[54:58])
            dst = socket.inet_ntop(socket.AF_INET6, pkt[38:54])
        else:
            continue
        if any(lo_port <= p <= hi_port for p in ports):
            count[(addr[0], dst)] += 1
    s.close()
    return count, True


def measure(mode: str, n: int, seconds: float, domains: range) -> dict:
    with claim_domain_id(domains) as claim:
        env = {k: v for k, v in os.environ.items() if k not in discovery.PROFILE_VARIABLES}
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(claim.id))
        if mode == "profile":
            discovery.apply(env)
        procs = [subprocess.Popen([sys.executable, "-c", IDLE], env=env, stdout=subprocess.PIPE, text=True)
                 for _ in range(n)]
        try:
            for p in procs:
                assert p.stdout.readline().startswith("ready")
            time.sleep(10.0)  # a bench's settling time: every participant has met every other
            cpu0 = _cpu_s(p.pid for p in procs)
            count, rooted = _count(claim.id, seconds)
            cpu = _cpu_s(p.pid for p in procs) - cpu0
        finally:
            for p in procs:
                p.send_signal(signal.SIGINT)
            for p in procs:
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
    lo = sum(v for (iface, _), v in count.items() if iface == "lo")
    off = {f"{iface} {dst}": v for (iface, dst), v in count.items() if iface != "lo"}
    multicast = {f"{iface} {dst}": v for (iface, dst), v in count.items()
                 if dst.startswith("ff") or (dst[0].isdigit() and 224 <= int(dst.split(".")[0]) <= 239)}
    return {"mode": mode, "participants": n, "seconds": seconds, "cpu_ms": 1000 * cpu,
            "loopback_per_s": lo / seconds if rooted else None, "off_loopback": off, "multicast": multicast,
            "counted": rooted}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.discovery_cost", description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--modes", default="profile,none")
    ap.add_argument("--rounds", type=int, default=1, help="each mode this many times, in turn")
    ap.add_argument("--domains", default="110-209", help="ROS domain ids to claim one of (default 110-209)")
    args = ap.parse_args(argv)
    lo, hi = (int(x) for x in args.domains.split("-"))
    for r in range(args.rounds):
        for mode in [m.strip() for m in args.modes.split(",") if m.strip()]:
            m = measure(mode, args.participants, args.seconds, range(lo, hi + 1))
            dgrams = (f"{m['loopback_per_s']:.0f} loopback datagrams/s" if m["counted"]
                      else "(datagrams: root only)")
            print(f"round {r + 1} {mode:8s} {m['participants']} participants: {dgrams}, "
                  f"CPU {m['cpu_ms']:.0f} ms "
                  f"in {m['seconds']:g} s (all of them); off loopback {m['off_loopback'] or 'none'}; "
                  f"multicast {m['multicast'] or 'none'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
