"""``uuv-stack``: start ``uuv-sitl`` and ``uuv-autopilot`` as two processes with matching settings.

Output of both is forwarded line by line with a ``[sitl]`` / ``[autopilot]`` prefix. Ctrl-C or
SIGTERM stops both (exit 0). If the SITL finishes its ``--duration`` the autopilot is stopped
and the stack exits 0; if either process dies on its own, the other is stopped and the stack
exits non-zero. By default it runs in real time until stopped, ready for a ground station.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from autopilot.cli_common import ArgumentParser, fail
from autopilot.core.currents import CURRENT_MODEL_NAMES
from autopilot.core.reference import TRAJECTORIES
from autopilot.links.mavlink.endpoints import DEFAULT_URLS
from autopilot.vehicle.control_loop import CONTROLLERS

PROG = "uuv-stack"
BIN = Path(sys.executable).parent


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description=__doc__.splitlines()[0] if __doc__ else None)
    ap.add_argument("--speedup", type=float, default=1.0,
                    help="0 = lockstep as fast as possible, N = N x real time (default 1)")
    ap.add_argument("--duration", type=float, help="simulated seconds (default: until stopped)")
    ap.add_argument("--currents", choices=tuple(CURRENT_MODEL_NAMES))
    ap.add_argument("--seed", type=int)
    ap.add_argument("--params", nargs="+", default=[], metavar="FILE")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--controller", choices=CONTROLLERS, default="antsmc")
    ap.add_argument("--trajectory", choices=TRAJECTORIES, default="hold")
    ap.add_argument("--arm-on-start", action="store_true",
                    help="test aid: arm at the first navigation sample")
    ap.add_argument("--log-dir", metavar="DIR",
                    help="write sitl.csv, autopilot.csv and can.log into DIR")
    ap.add_argument("--state-dir", metavar="DIR",
                    help="the autopilot keeps its parameters and mission in DIR (default: "
                    "~/.local/state/uuv-autopilot)")
    ap.add_argument("--mavlink", action="append", metavar="URL",
                    help="MAVLink endpoint of the autopilot (repeatable; default udpout "
                    "127.0.0.1:14550 and :14540)")
    ap.add_argument("--can-interface", metavar="NAME")
    ap.add_argument("--can-channel", metavar="CHANNEL")
    ap.add_argument("--can-fd", action="store_true")
    return ap


def commands(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    common: list[str] = []
    if args.params:
        common += ["--params", *args.params]
    for item in args.set:
        common += ["--set", item]
    for flag in ("can_interface", "can_channel"):
        value = getattr(args, flag)
        if value is not None:
            common += [f"--{flag.replace('_', '-')}", value]
    if args.can_fd:
        common.append("--can-fd")
    # the simulated DVL's clock is the simulation's (its Unix time 0 at t = 0), and the
    # autopilot is told so: in lockstep, simulation time does not run with the wall clock
    sitl = [str(BIN / "uuv-sitl"), "--speedup", repr(args.speedup), "--dvl-epoch", "0",
            *common]
    if args.duration is not None:
        sitl += ["--duration", repr(args.duration)]
    if args.currents is not None:
        sitl += ["--currents", args.currents]
    if args.seed is not None:
        sitl += ["--seed", str(args.seed)]
    ap = [str(BIN / "uuv-autopilot"), "--controller", args.controller,
          "--trajectory", args.trajectory, "--dvl-epoch", "0", *common]
    if args.arm_on_start:
        ap.append("--arm-on-start")
    if args.state_dir:
        state = Path(args.state_dir)
        ap += ["--param-file", str(state / "params.parm"),
               "--mission-file", str(state / "mission.json")]
    # the SITL's position fixes (USBL_ENABLE, MOCAP_ENABLE, NAV_SOURCE 2) reach the autopilot
    # as a companion computer's drivers send them: MAVLink on a UDP port of its own
    fixes = _free_udp_port()
    for url in [*(args.mavlink or DEFAULT_URLS), f"udpin:127.0.0.1:{fixes}"]:
        ap += ["--mavlink", url]
    sitl += ["--fixes-to", f"udpout:127.0.0.1:{fixes}"]
    if args.log_dir:
        d = Path(args.log_dir)
        sitl += ["--log", str(d / "sitl.csv"), "--can-log", str(d / "can.log")]
        ap += ["--log", str(d / "autopilot.csv")]
    return sitl, ap


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _forward(stream: IO[str], prefix: str) -> None:
    for line in stream:
        print(f"[{prefix}] {line}", end="", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.log_dir:
        try:
            Path(args.log_dir).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            fail(PROG, f"cannot create --log-dir {args.log_dir}: {exc.strerror}")
    sitl_cmd, ap_cmd = commands(args)
    stopping = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stopping.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    procs: dict[str, subprocess.Popen[str]] = {}
    threads = []
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    code = 0
    try:
        for name, cmd in (("autopilot", ap_cmd), ("sitl", sitl_cmd)):
            if stopping.is_set():  # stopped while starting: start no more
                break
            # own process group: a terminal's Ctrl-C reaches the stack only, which stops the
            # children with SIGTERM (no KeyboardInterrupt traceback of a child still importing)
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 text=True, env=env, process_group=0)
            procs[name] = p
            assert p.stdout is not None
            th = threading.Thread(target=_forward, args=(p.stdout, name), daemon=True)
            th.start()
            threads.append(th)
        while not stopping.is_set():
            sitl_rc, ap_rc = procs["sitl"].poll(), procs["autopilot"].poll()
            if sitl_rc is not None:
                if sitl_rc != 0:
                    print(f"{PROG}: uuv-sitl exited with code {sitl_rc}", flush=True)
                    code = sitl_rc
                break
            if ap_rc is not None:
                print(f"{PROG}: uuv-autopilot exited unexpectedly with code {ap_rc}", flush=True)
                code = ap_rc or 1
                break
            time.sleep(0.05)
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for name, p in procs.items():
            try:
                rc = p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                rc = p.wait()
                print(f"{PROG}: {name} did not stop on SIGTERM; killed", flush=True)
                code = code or 1
            # stopped by our SIGTERM: 0 from the loop, 143 during its start-up, or killed by it
            # before its handlers were installed
            if rc not in (0, 128 + signal.SIGTERM, -signal.SIGTERM) and code == 0 \
                    and not stopping.is_set():
                code = rc if rc > 0 else 1
        for th in threads:
            th.join(timeout=2)
    return code


if __name__ == "__main__":
    sys.exit(main())
