"""A scripted ground station for ``make demo``: starts the stack, arms, switches to GUIDED,
flies a square at 1 m depth with position setpoints, surfaces, disarms, prints what happened.

It listens where every PX4/ArduPilot SITL user's ground station listens, udp 127.0.0.1:14550
(the autopilot's default ``udpout``), with pymavlink, so it is an ordinary MAVLink client.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from autopilot.cli_common import ArgumentParser  # noqa: E402

ml = mavutil.mavlink
GUIDED, SURFACE = 4, 9
BIN = Path(sys.executable).parent


class Demo:
    def __init__(self, url: str) -> None:
        self.c = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.last_beat = 0.0
        self.texts: list[str] = []

    def recv(self, kind: str, timeout: float, cond: Any = None) -> Any:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if time.monotonic() - self.last_beat > 0.5:
                self.c.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self.last_beat = time.monotonic()
            m = self.c.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            if m.get_type() == "STATUSTEXT":
                self.texts.append(m.text)
                print(f"  vehicle: {m.text}")
            if m.get_type() == kind and (cond is None or cond(m)):
                return m
        raise TimeoutError(f"no {kind} within {timeout:g} s")

    def command(self, cmd: int, *p: float) -> int:
        params = list(p) + [0.0] * (7 - len(p))
        self.c.mav.command_long_send(1, 1, cmd, 0, *params)
        return int(self.recv("COMMAND_ACK", 5, lambda m: m.command == cmd).result)

    def goto(self, x: float, y: float, z: float, tol: float = 0.05, timeout: float = 60.0
             ) -> tuple[float, float]:
        start = self.recv("LOCAL_POSITION_NED", 5)
        self.c.mav.set_position_target_local_ned_send(
            0, 1, 1, ml.MAV_FRAME_LOCAL_NED, 0b100111111000, x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)
        m = self.recv("LOCAL_POSITION_NED", timeout, lambda m: (
            (m.x - x) ** 2 + (m.y - y) ** 2 + (m.z - z) ** 2) ** 0.5 < tol
            and (m.vx ** 2 + m.vy ** 2 + m.vz ** 2) ** 0.5 < 0.02)
        return (m.time_boot_ms - start.time_boot_ms) * 1e-3, (
            (m.x - x) ** 2 + (m.y - y) ** 2 + (m.z - z) ** 2) ** 0.5


def fly(url: str) -> int:
    d = Demo(url)
    hb = d.recv("HEARTBEAT", 30, lambda m: m.get_srcComponent() == 1)
    print(f"connected: system {hb.get_srcSystem()}, {mavutil.mode_string_v10(hb)}, "
          f"type {hb.type} (submarine), autopilot {hb.autopilot} (generic)")
    d.recv("SYS_STATUS", 30,
           lambda m: m.onboard_control_sensors_health & ml.MAV_SYS_STATUS_PREARM_CHECK)
    if d.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, 0) != ml.MAV_RESULT_ACCEPTED:
        print("GUIDED refused")
        return 1
    if d.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) != ml.MAV_RESULT_ACCEPTED:
        print("arming refused")
        return 1
    print("GUIDED, armed; flying a 2 m square at 1 m depth (position setpoints, reference model)")
    legs = [(0.0, 0.0, 1.0), (2.0, 0.0, 1.0), (2.0, 2.0, 1.0), (0.0, 2.0, 1.0), (0.0, 0.0, 1.0)]
    rows = []
    for x, y, z in legs:
        dt, err = d.goto(x, y, z)
        rows.append((x, y, z, dt, err))
        print(f"  reached ({x:.1f}, {y:.1f}, {z:.1f}) m in {dt:5.1f} s (vehicle time), "
              f"error {err * 1000:.1f} mm")
    d.command(ml.MAV_CMD_DO_SET_MODE, 1, SURFACE, 0)
    d.recv("LOCAL_POSITION_NED", 60, lambda m: m.z < 0.06)
    print("SURFACE: at the surface")
    d.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    d.recv("HEARTBEAT", 5, lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    print(f"disarmed. Square flown in {sum(r[3] for r in rows):.1f} s of vehicle time; "
          f"worst arrival error {max(r[4] for r in rows) * 1000:.1f} mm")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m tools.demo_gcs", description=__doc__)
    ap.add_argument("--url", default="udpin:127.0.0.1:14550",
                    help="where to listen (default: the autopilot's default GCS endpoint)")
    ap.add_argument("--stack", action="store_true",
                    help="start uuv-stack (speed-up 5, paper currents) and stop it afterwards")
    ap.add_argument("--speedup", type=float, default=5.0)
    args = ap.parse_args(argv)
    stack = None
    if args.stack:
        stack = subprocess.Popen([str(BIN / "uuv-stack"), "--speedup", str(args.speedup)],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        return fly(args.url)
    except TimeoutError as exc:
        print(f"demo failed: {exc}")
        return 1
    finally:
        if stack is not None:
            stack.send_signal(signal.SIGINT)
            stack.wait(20)


if __name__ == "__main__":
    sys.exit(main())
