"""The scripted ground station of ``make demo``: the paper's helix flown as a mission.

It starts the stack (``uuv-stack``: lockstep SITL at 10x real time under the paper's water
currents, seed 1), uploads ``missions/paper-helix.waypoints`` over MAVLink with the mission
protocol, switches to AUTO, arms, follows MISSION_ITEM_REACHED until the mission completes
(NAV_LAND: the vehicle surfaces and stops its thrusters), disarms and stops the stack. Then
it prints the tracking metrics of the flight and writes the figures, from the two processes'
logs (``uuv-plot --armed``).

It listens where every PX4/ArduPilot SITL user's ground station listens, udp 127.0.0.1:14550
(the autopilot's default ``udpout``), with pymavlink: an ordinary MAVLink client.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from autopilot.cli_common import ArgumentParser
from autopilot.links.mission_file import MissionFileError, load_mission_file
from tools.mission_cli import MissionClient, TransferError, ml

AUTO = 3
BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]


def command(c: MissionClient, cmd: int, *p: float) -> int:
    params = list(p) + [0.0] * (7 - len(p))
    for _ in range(3):
        c.c.mav.command_long_send(1, 1, cmd, 0, *params)
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            ack = c._recv({"COMMAND_ACK"}, end - time.monotonic())
            if ack is not None and ack.command == cmd:
                return int(ack.result)
    raise TransferError(f"no COMMAND_ACK for command {cmd}")


def fly(url: str, mission: Path, timeout: float) -> int:
    items = load_mission_file(mission)
    c = MissionClient(url, say=lambda s: print(f"  vehicle: {s[len('vehicle: '):]}"
                                              if s.startswith("vehicle: ") else s))
    c.connect(30)
    print(f"connected to system 1 on {url}")
    while True:  # wait for the pre-arm checks (navigation and ESCs healthy)
        st = c._recv({"SYS_STATUS"}, 30)
        if st is None:
            raise TransferError("no SYS_STATUS within 30 s")
        if st.onboard_control_sensors_health & ml.MAV_SYS_STATUS_PREARM_CHECK:
            break
    c.upload(items)
    print(f"uploaded {mission.name}: {len(items)} items over the MAVLink mission protocol")
    if command(c, ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0) != ml.MAV_RESULT_ACCEPTED:
        print("AUTO refused")
        return 1
    if command(c, ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) != ml.MAV_RESULT_ACCEPTED:
        print("arming refused")
        return 1
    print("AUTO, armed: flying the mission under the paper's water currents")
    t_start, last = None, None
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = c._recv({"MISSION_ITEM_REACHED", "MISSION_CURRENT", "LOCAL_POSITION_NED"}, 5)
        if m is None:
            continue
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            t_start = m.time_boot_ms * 1e-3 if t_start is None else t_start
            last = m
        elif kind == "MISSION_ITEM_REACHED":
            it = items[m.seq]
            print(f"  reached item {m.seq} ({it.name})")
        elif m.mission_state == 5:  # MISSION_STATE_COMPLETE
            break
    else:
        print(f"the mission did not complete within {timeout:g} s wall")
        return 1
    command(c, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    if last is not None and t_start is not None:
        print(f"mission complete in {last.time_boot_ms * 1e-3 - t_start:.1f} s of vehicle "
              f"time; at ({last.x:.2f}, {last.y:.2f}) m, depth {last.z:.2f} m; disarmed")
    c.close()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m tools.demo_gcs", description=__doc__)
    ap.add_argument("--url", default="udpin:127.0.0.1:14550",
                    help="where to listen (default: the autopilot's default GCS endpoint)")
    ap.add_argument("--mission", default=str(ROOT / "missions" / "paper-helix.waypoints"))
    ap.add_argument("--out", default="out/mission", help="logs, state and plots (default "
                    "out/mission)")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=120.0, help="s wall for the mission")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if not Path(args.mission).is_file():
        ap.error(f"no mission file {args.mission}")
    out.mkdir(parents=True, exist_ok=True)
    (out / "state" / "mission.json").unlink(missing_ok=True)  # a fresh vehicle every time
    stack = subprocess.Popen(
        [str(BIN / "uuv-stack"), "--speedup", str(args.speedup), "--currents", "paper",
         "--seed", str(args.seed), "--state-dir", str(out / "state"), "--log-dir", str(out)],
        stdout=open(out / "stack.log", "w"), stderr=subprocess.STDOUT)  # noqa: SIM115
    try:
        rc = fly(args.url, Path(args.mission), args.timeout)
    except (TransferError, MissionFileError) as exc:
        print(f"demo failed: {exc}")
        rc = 1
    finally:
        stack.send_signal(signal.SIGINT)
        stack.wait(30)
    if rc != 0:
        print(f"stack output: {out / 'stack.log'}")
        return rc
    plots = out / "plots"
    r = subprocess.run([str(BIN / "uuv-plot"), str(out / "sitl.csv"),
                        str(out / "autopilot.csv"), "--armed", "--metrics", "--out",
                        str(plots)], capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stdout + r.stderr)
        return 1
    lines = r.stdout.splitlines()
    table = [ln for ln in lines if not ln.endswith(".png")]
    print("\ntracking while armed (autopilot reference vs SITL pose, paper currents, seed "
          f"{args.seed}):")
    print("\n".join(table[2:]))  # the title names the files; the rows say it all
    print(f"\nfigures: {plots}/ ({sum(ln.endswith('.png') for ln in lines)} PNG); logs: {out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
