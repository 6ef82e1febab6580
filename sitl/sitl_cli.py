"""``uuv-sitl``: the SITL process (plant, currents, simulated navigation source and ESCs on CAN)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from autopilot.cli_common import (
    ArgumentParser,
    add_can_options,
    add_param_options,
    fail,
    on_stop_signals,
    open_can,
    params_from_args,
    stop_during_start_up,
)
from autopilot.core.currents import CURRENT_MODEL_NAMES
from autopilot.links.can_node import CanNode
from autopilot.links.csv_log import CsvLogWriter
from autopilot.links.parm_file import ParamFileError
from autopilot.vehicle.param_registry import ParamError, ParamSet
from sitl.accessory_sim import AccessoryBank
from sitl.can_faults import FaultSpec, FaultSpecError, FaultyIO
from sitl.plant_runner import SimulationDiverged
from sitl.position_fixes import PositionFixes, UdpSender, udp_target
from sitl.sensor_bank import SensorBank
from sitl.sensor_bank import enabled as sensors_enabled
from sitl.sitl_process import SitlProcess

PROG = "uuv-sitl"


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="Simulate the VTec U-IV and its CAN navigation "
                        "source and ESCs for uuv-autopilot.")
    ap.add_argument("--speedup", type=float, default=1.0,
                    help="0 = lockstep as fast as possible, N = N x real time (default 1)")
    ap.add_argument("--duration", type=float, help="simulated seconds, then stop (default: run "
                    "until Ctrl-C / SIGTERM)")
    ap.add_argument("--currents", choices=tuple(CURRENT_MODEL_NAMES),
                    help="current model (parameter CUR_MODEL)")
    ap.add_argument("--seed", type=int, help="current noise seed (parameter SIM_SEED)")
    ap.add_argument("--start-depth", type=float, default=0.0, metavar="M",
                    help="depth of the vehicle at the start (default 0, the surface)")
    ap.add_argument("--start-timeout", type=float, default=30.0, metavar="S",
                    help="lockstep: wall seconds to wait for the autopilot (default 30)")
    add_param_options(ap)
    add_can_options(ap)
    ap.add_argument("--log", metavar="CSV", help="plant-side run log (CSV schema of uuv-sim)")
    ap.add_argument("--accessory-log", metavar="CSV",
                    help="accessory commands and arrivals (lights, camera tilt, gripper, relays)")
    ap.add_argument("--can-log", metavar="FILE",
                    help="record every CAN frame (python-can format by extension; .log = candump)")
    ap.add_argument("--dvl-epoch", type=float, metavar="UNIX_S",
                    help="the simulated DVL's clock: this Unix time + simulation time (default: "
                    "the wall clock at start, as an NTP-synced A50; 0 makes its time_of_validity "
                    "the simulation time itself, for a client in lockstep)")
    ap.add_argument("--fixes-to", metavar="udpout:HOST:PORT",
                    help="where the position fixes go (USBL_ENABLE, MOCAP_ENABLE, NAV_SOURCE 2): "
                    "the autopilot's MAVLink UDP port, as a companion computer's driver sends")
    ap.add_argument("--can-faults", metavar="SPEC",
                    help="test aid: a faulty bus on the SITL's transmit side, e.g. "
                    "loss=0.1,dup=0.02,reorder=0.02,junk=0.01,seed=1 (sitl/can_faults.py)")
    return ap


def resolve(args: argparse.Namespace) -> ParamSet:
    params = params_from_args(args)
    if args.currents is not None:
        params.set("CUR_MODEL", int(CURRENT_MODEL_NAMES[args.currents]))
    if args.seed is not None:
        params.set("SIM_SEED", args.seed)
    return params


@stop_during_start_up(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not (math.isfinite(args.speedup) and args.speedup >= 0):
        fail(PROG, f"--speedup must be 0 (lockstep) or a positive factor, got {args.speedup:g}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        fail(PROG, f"--duration must be a positive number of seconds, got {args.duration:g}")
    if args.dvl_epoch is not None and not (math.isfinite(args.dvl_epoch)
                                           and args.dvl_epoch >= 0):
        fail(PROG, f"--dvl-epoch must be a Unix time >= 0 in seconds, got {args.dvl_epoch:g}")
    if not math.isfinite(args.start_depth):
        fail(PROG, f"--start-depth must be a finite number of metres, got {args.start_depth:g}")
    try:
        params = resolve(args)
    except (ParamError, ParamFileError) as exc:
        fail(PROG, str(exc))
    faults = None
    if args.can_faults:
        try:
            faults = FaultSpec.parse(args.can_faults)
        except FaultSpecError as exc:
            fail(PROG, str(exc))
    fixes, fixes_out = None, None
    if int(params["USBL_ENABLE"]) or int(params["MOCAP_ENABLE"]) or int(params["NAV_SOURCE"]) == 2:
        if not args.fixes_to:
            fail(PROG, "position fixes are on (USBL_ENABLE, MOCAP_ENABLE or NAV_SOURCE 2) but "
                 "--fixes-to udpout:HOST:PORT (the autopilot's MAVLink port) is not given")
        try:
            fixes_out = UdpSender(udp_target(args.fixes_to))
            fixes = PositionFixes(params, fixes_out)
        except ValueError as exc:
            fail(PROG, str(exc))
        except OSError as exc:
            fail(PROG, f"cannot send the position fixes to {args.fixes_to}: {exc.strerror}")
    bus, listeners = open_can(PROG, args)
    node = CanNode(bus, {int(params["CAN_NODE_NAV"]), int(params["CAN_NODE_ESC"]),
                         int(params["CAN_NODE_ACC"])},
                   fd=args.can_fd, listeners=listeners)
    faulty = None
    if faults is not None:
        faulty = FaultyIO(node.io, faults)
        node.io = faulty  # type: ignore[assignment]
    log = CsvLogWriter(args.log) if args.log else None
    try:
        acc_log = open(args.accessory_log, "w", buffering=1) if args.accessory_log else None
    except OSError as exc:
        node.close()
        fail(PROG, f"cannot write --accessory-log {args.accessory_log}: {exc.strerror}")
    sensors = None
    if sensors_enabled(params):
        def sensors(publish: Callable[[Any], object]) -> SensorBank:
            return SensorBank(params, publish, args.dvl_epoch)
    try:
        proc = SitlProcess(params, node, args.speedup, args.duration, log, args.start_timeout,
                           say=lambda m: print(f"{PROG}: {m}", flush=True),
                           accessories=AccessoryBank(params, acc_log), sensors=sensors,
                           eta0=np.array([0.0, 0.0, args.start_depth, 0.0, 0.0, 0.0]),
                           fixes=fixes)
    except OSError as exc:
        node.close()
        fail(PROG, f"cannot serve the DVL on tcp 127.0.0.1:{int(params['DVL_PORT'])}: "
             f"{exc.strerror}")
    if proc.sensors is not None:
        print(f"{PROG}: sensors on: IMU {params['IMU_RATE']:g} Hz, magnetometer "
              f"{params['MAG_RATE']:g} Hz, pressure {params['BARO_RATE']:g} Hz on CAN node "
              f"{int(params['CAN_NODE_NAV'])}; DVL-A50 JSON API on tcp "
              f"127.0.0.1:{proc.sensors.dvl_server.port} (its clock: Unix "
              f"{proc.sensors.dvl.epoch_us * 1e-6:.6f} s + simulation time)", flush=True)

    def stop() -> None:
        proc.stop_requested = True

    on_stop_signals(stop)
    if fixes is not None:
        kind = {0: "off", 1: "GPS_INPUT", 2: "GLOBAL_VISION_POSITION_ESTIMATE"}
        print(f"{PROG}: position fixes to {args.fixes_to}: USBL "
              f"{kind[int(params['USBL_ENABLE'])]}, motion capture ODOMETRY "
              f"{'on' if fixes.mocap_on else 'off'}", flush=True)
    mode = "lockstep" if args.speedup == 0 else f"{args.speedup:g}x real time"
    print(f"{PROG}: {mode}, dt {params['SIM_DT']:g} s, bus "
          f"{node.channel}, nodes nav {int(params['CAN_NODE_NAV'])} "
          f"esc {int(params['CAN_NODE_ESC'])}", flush=True)
    code = 0
    try:
        report = proc.run()
    except SimulationDiverged as exc:
        print(f"{PROG}: error: simulation diverged: {exc}", file=sys.stderr)
        report = proc.report
        code = 1
    finally:
        if log is not None:
            log.close()
        if acc_log is not None:
            acc_log.close()
        node.close()
        if proc.sensors is not None:
            proc.sensors.close()
        if fixes_out is not None:
            fixes_out.close()
    st = node.stats
    print(f"{PROG}: simulated {report.sim_time:.2f} s in {report.wall_time:.2f} s wall "
          f"({report.speed:.1f}x real time), {report.steps} steps, lockstep misses "
          f"{report.lockstep_misses}, overruns {report.overruns}, ESC timeouts "
          f"{report.esc_timeouts}, frames rx {st.frames} bad {st.error_total}"
          + (f" {dict(sorted(st.errors.items()))}" if st.errors else ""), flush=True)
    for line in node.intruders.take_news():
        print(f"{PROG}: {line}", flush=True)
    print(f"{PROG}: CAN isolation: foreign-channel frames {node.foreign}, nodes in our roles "
          f"{node.intruders.summary()}", flush=True)
    print(f"{PROG}: accessories: {proc.accessories.summary()}", flush=True)
    if proc.sensors is not None:
        print(f"{PROG}: sensors published: {proc.sensors.summary()}", flush=True)
    if fixes is not None:
        print(f"{PROG}: position fixes sent to {args.fixes_to}: {fixes.summary()}", flush=True)
    if faulty is not None:
        print(f"{PROG}: injected faults: {faulty.counts}", flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
