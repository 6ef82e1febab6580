"""``uuv-autopilot``: the autopilot process. CAN in (navigation, ESC status), CAN out (commands).

One control step per navigation sample, timed by the sample's timestamp; the process never
sleeps to pace control. The RawCommand answering a sample carries that sample's transfer ID,
which is how a lockstep SITL recognises the answer (a plain incrementing ID to any other node).
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.cli_common import (
    ArgumentParser,
    add_can_options,
    add_param_options,
    fail,
    hold_stop_signals,
    on_stop_signals,
    open_can,
    params_from_args,
    stop_during_start_up,
)
from autopilot.core.mission import MissionError, check_item, check_mission
from autopilot.core.reference import TRAJECTORIES
from autopilot.core.thrust_curve import command_from_thrust, thrust_from_command
from autopilot.links.can_node import CanNode, Received
from autopilot.links.can_sensors import CanSensorDecoder
from autopilot.links.csv_log import NAN3, NAN6, NAN9, SD_COLUMNS, CsvLogWriter
from autopilot.links.dronecan.messages import (
    ACTUATOR_MAX,
    CMD_UNITLESS,
    ActuatorCommand,
    ArrayCommand,
    EscStatus,
    GlobalNavigationSolution,
    NodeStatus,
    RawCommand,
)
from autopilot.links.dvl_a50 import DvlA50Client
from autopilot.links.mavlink.endpoints import DEFAULT_URLS, EndpointError, Endpoints, TlogWriter
from autopilot.links.mavlink.params import ParamService, default_user_file
from autopilot.links.mavlink.server import MavlinkServer
from autopilot.links.mission_file import MissionStore, default_store_file
from autopilot.links.nav_solution import nav_sample
from autopilot.links.onboard_logs import OnboardLogs
from autopilot.links.parm_file import ParamFileError
from autopilot.links.run_marker import RunMarker
from autopilot.links.systemd_notify import SystemdNotifier
from autopilot.vehicle.control_loop import CONTROLLERS, warm_up
from autopilot.vehicle.nav_input import BadNavigation, NavSample
from autopilot.vehicle.navigator import ESTIMATOR, INS, SOURCE_NAMES, Navigator
from autopilot.vehicle.param_registry import ParamError, ParamSet
from autopilot.vehicle.vehicle import Vehicle

PROG = "uuv-autopilot"
HEALTH_PERIOD = 0.1  # s wall
ACCESSORY_PERIOD = 0.1  # s wall: accessory commands (ArrayCommand) at 10 Hz, and at a change
POLL = 0.005  # s wall: the longest the loop blocks when the bus is silent (MAVLink latency)
SERVICE_PERIOD = 0.002  # s wall: MAVLink receive and telemetry at most this often


class AutopilotProcess:
    def __init__(self, params: ParamSet, node: CanNode, vehicle: Vehicle,
                 log: CsvLogWriter | None = None, say: Callable[[str], None] = print,
                 mavlink: MavlinkServer | None = None) -> None:
        self.params = params
        self.node = node
        self.vehicle = vehicle
        self.mavlink = mavlink
        self.escs: dict[int, EscStatus] = {}
        self.log = log
        self.say = say
        self.node_id = int(params["CAN_NODE_AP"])
        self.nav_id = int(params["CAN_NODE_NAV"])
        self.esc_id = int(params["CAN_NODE_ESC"])
        self.full_scale = params["THR_MAX"]
        self.stop_requested = False
        self.reboot = False
        self.commands_sent = 0
        self.latencies: list[float] = []
        self._boot = time.monotonic()
        self._bad_reported = 0
        self.systemd = SystemdNotifier()
        self.dvl: DvlA50Client | None = None  # the DVL's TCP link (NAV_SOURCE 1)
        self.dvl_address = ("127.0.0.1", int(params["DVL_PORT"]))
        self.dvl_offset: float | None = None  # DVL clock - ours (s); None: measured
        self._nav_said: int | None = None
        self._dvl_said = (0, 0)  # (connects, drops) of the DVL's link last said
        self.sensors = CanSensorDecoder(params["BARO_P_ATM"], params["BARO_RHO"],
                                        params["MDL_WEIGHT"] / params["MDL_MASS"])

    def start_navigation(self, dvl: str | None, dvl_epoch: float | None) -> None:
        """The DVL's address (HOST:PORT, default 127.0.0.1:DVL_PORT) and clock (its Unix time
        at our time 0; None: measured from its reports), then the source NAV_SOURCE names."""
        if dvl:
            host, _, port = dvl.rpartition(":")
            self.dvl_address = (host.strip("[]") or "127.0.0.1", int(port))
        self.dvl_offset = dvl_epoch
        self.nav_source_changed()

    @property
    def navigator(self) -> Navigator | None:
        return self.vehicle.navigator

    def nav_source_changed(self) -> None:
        """NAV_SOURCE (switched only while disarmed; the vehicle makes its estimator): the
        DVL's link for 1."""
        source = INS if self.navigator is None else self.navigator.source
        if source == self._nav_said:
            return
        self._nav_said = source
        if source == ESTIMATOR and self.dvl is None:
            self.dvl = DvlA50Client(*self.dvl_address, offset=self.dvl_offset).start()
        self.say(f"navigation source: {SOURCE_NAMES[source]}" + (
            f", DVL at {self.dvl_address[0]}:{self.dvl_address[1]}" if source == ESTIMATOR
            else ""))

    def handle(self, r: Received) -> None:
        m = r.message
        if isinstance(m, GlobalNavigationSolution):
            if r.source != self.nav_id:
                self.node.intruders.seen("navigation source", r.source, self.nav_id)
                return
            if self.navigator is not None:  # the INS message is only the control tick
                est = self.navigator.sample()
                if est is None:  # aligning: no navigation yet; answer the tick with zeros
                    self.node.publish(RawCommand((0,) * 6), self.node_id,
                                      transfer_id=r.transfer_id)
                    return
                sample = NavSample(m.timestamp_us * 1e-6, est.eta, est.nu)
            else:
                try:
                    sample = nav_sample(m, self.vehicle.origin)
                except BadNavigation:
                    self.vehicle.reject_sample("non_finite")
                    return
            thrust = self.vehicle.on_nav(sample, r.timestamp)
            if thrust is None:
                return
            cmd = command_from_thrust(thrust, self.full_scale)
            self.node.publish(RawCommand(cmd), self.node_id, transfer_id=r.transfer_id)
            self.commands_sent += 1
            # control latency: last navigation frame received -> RawCommand sent
            self.latencies.append(time.monotonic() - r.timestamp)
            if len(self.latencies) > 200_000:
                del self.latencies[:100_000]
            if self.log is not None:
                self._log_row(sample.t, sample.eta, sample.nu, cmd)
        elif self.navigator is not None and r.source == self.nav_id and \
                (got := self.sensors.decode(m)) is not None:
            self.navigator.feed(got)
        elif isinstance(m, EscStatus) and r.source == self.esc_id:
            self.vehicle.on_esc_status(m.esc_index, r.timestamp, m.error_count)
            self.escs[m.esc_index] = m
            if self.navigator is not None:  # the thrusters' field on the magnetometer
                self.navigator.motor_current = sum(e.current for e in self.escs.values()
                                                   if math.isfinite(e.current))
        elif isinstance(m, (RawCommand, ArrayCommand)):  # a second autopilot on the bus
            self.node.intruders.seen("autopilot", r.source, self.node_id)

    def _log_row(self, t: float, eta: np.ndarray, nu: np.ndarray, cmd: tuple[int, ...]) -> None:
        assert self.log is not None
        out = self.vehicle.last_output
        applied = thrust_from_command(cmd, self.full_scale).tolist()
        if out is None:
            ref, k1, s = NAN6, NAN6, NAN6
        else:
            ref, k1, s = out.ref.eta.tolist(), out.K1.tolist(), out.s.tolist()
        nav = self.navigator  # the estimate's standard deviations (NaN on the INS solution)
        sd = NAN9 if nav is None or not nav.aligned else [nav.est.sd()[c] for c in SD_COLUMNS]
        self.log.write_row([t, *eta.tolist(), *nu.tolist(), *ref, *applied, *k1, *s, *NAN3,
                            *sd])

    def send_accessories(self) -> None:
        """The accessories' outputs as actuator.ArrayCommand (15 actuators per message)."""
        acc = self.vehicle.accessories
        acc.changed = False
        cmds = [ActuatorCommand(aid, CMD_UNITLESS, value) for aid, value in acc.commands()]
        for i in range(0, len(cmds), ACTUATOR_MAX):
            self.node.publish(ArrayCommand(tuple(cmds[i:i + ACTUATOR_MAX])), self.node_id)

    def run(self) -> None:
        next_status = time.monotonic()
        next_health = next_status
        next_service = next_status
        next_accessories = next_status
        # the compiled control step and mixer, loaded from numba's cache (or compiled, seconds,
        # on a first start), before READY=1 and the first heartbeat: never on the control path
        warm_up()
        # everything built so far lives for the whole run: keep it out of the cyclic garbage
        # collector, and collect rarely, so a collection never stalls a control step (a full
        # collection of the start-up heap takes milliseconds; the loop allocates no cycles)
        gc.collect()
        gc.freeze()
        gc.set_threshold(100_000, 50, 1000)
        self.systemd.notify("READY=1")
        while not self.stop_requested:
            for r in self.node.poll(POLL):
                self.handle(r)
            wall = time.monotonic()
            self.systemd.ping(wall)
            if self.dvl is not None and self.navigator is not None:
                for got in self.dvl.take():
                    self.navigator.feed(got)
            if self.mavlink is not None and wall >= next_service:
                next_service = wall + SERVICE_PERIOD
                for msg, sender in self.mavlink.ep.receive():
                    self.mavlink.handle(msg, sender)
                    # a navigation sample that arrived meanwhile is answered before the next
                    # message: a flood of ground-station traffic does not delay control
                    for r in self.node.poll(0.0):
                        self.handle(r)
                self.mavlink.service(wall)
                if self.mavlink.reboot_requested:
                    self.say("reboot requested over MAVLink")
                    self.reboot = True
                    return
            if wall >= next_status:
                health = 0 if self.vehicle.health.nav_ok else 1
                self.node.publish(NodeStatus(uptime_sec=int(wall - self._boot), health=health),
                                  self.node_id)
                next_status += 1.0
            if wall >= next_health:
                self.vehicle.check_health(wall)
                next_health = wall + HEALTH_PERIOD
                self._report(wall)
            if wall >= next_accessories or self.vehicle.accessories.changed:
                next_accessories = wall + ACCESSORY_PERIOD
                self.send_accessories()
            if self.vehicle.take_zero_command():  # a failsafe cut the thrust: say it to the ESCs
                self.node.publish(RawCommand((0,) * 6), self.node_id)
                self.commands_sent += 1

    def _dvl_link_events(self) -> list[str]:
        """The DVL's TCP link going and coming back, each said once."""
        d = self.dvl
        if d is None:
            return []
        out = []
        connects, drops = self._dvl_said
        if d.drops > drops:
            out.append(f"DVL link lost ({d.last_error}): reconnecting")
            drops = d.drops
        if d.connects > connects and d.connected:
            out.append(f"DVL connected at {d.host}:{d.port}")
            connects = d.connects
        self._dvl_said = (connects, drops)
        return out

    def _report(self, wall: float) -> None:
        self.nav_source_changed()
        events = self.vehicle.take_events()
        if self.navigator is not None:
            events += self.navigator.take_events()
        events += self._dvl_link_events()
        for event in events:
            self.say(event)
            if self.mavlink is not None:
                severity = 2 if event.startswith("Failsafe") and "cleared" not in event \
                    else 4 if any(w in event for w in ("lost", "stale", "non-finite",
                                                       "rejected", "errors")) else 6
                self.mavlink.statustext(event, severity)
        if self.mavlink is not None:
            for line in self.mavlink.ep.error_reports(wall):
                self.say(line)
        for line in self.node.intruders.take_news():
            self.say(line)
            if self.mavlink is not None:
                self.mavlink.statustext(line, 4)  # MAV_SEVERITY_WARNING
        st = self.node.stats
        if st.error_total > self._bad_reported:
            self.say(f"CAN: {st.error_total - self._bad_reported} bad frames ignored "
                     f"(total {dict(sorted(st.errors.items()))})")
            self._bad_reported = st.error_total
        if self.node.send_errors:
            self.say(f"CAN: {self.node.send_errors} frames could not be sent (bus error)")
            self.node.send_errors = 0


class _Tee:
    """Several log writers as one: the file asked for by flag and the run's onboard log."""

    def __init__(self, sinks: list[Any]) -> None:
        self.sinks = sinks

    def write(self, data: bytes) -> None:
        for s in self.sinks:
            s.write(data)

    def write_row(self, row: list[float]) -> None:
        for s in self.sinks:
            s.write_row(row)

    def close(self) -> None:
        for s in self.sinks:
            s.close()


def _tee(*writers: Any) -> Any:
    sinks = [w for w in writers if w is not None]
    return None if not sinks else sinks[0] if len(sinks) == 1 else _Tee(sinks)


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(prog=PROG, description="The VTec U-IV autopilot: ANTSMC and thruster "
                        "mixer on DroneCAN.")
    add_param_options(ap)
    add_can_options(ap)
    ap.add_argument("--controller", choices=CONTROLLERS, default="antsmc")
    ap.add_argument("--trajectory", choices=TRAJECTORIES, default="hold",
                    help="reference flown once armed (default hold: the pose at arming)")
    ap.add_argument("--arm-on-start", action="store_true",
                    help="test aid: arm at the first navigation sample (no ground station)")
    ap.add_argument("--log", metavar="CSV", help="controller-side run log (CSV schema of uuv-sim, "
                    "plus the estimate's standard deviations sd_x ... sd_w)")
    ap.add_argument("--can-log", metavar="FILE", help="record every CAN frame (python-can format)")
    ap.add_argument("--dvl", metavar="HOST:PORT", help="the DVL's JSON API with NAV_SOURCE 1 "
                    "(default 127.0.0.1:DVL_PORT; a real A50 is at its own address)")
    ap.add_argument("--dvl-epoch", type=float, metavar="UNIX_S", help="the DVL clock's reading "
                    "at our time 0 (the SITL's --dvl-epoch); default: measured from its reports")
    ap.add_argument("--mavlink", action="append", metavar="URL",
                    help="MAVLink endpoint, pymavlink style (udpout:, udpin:, tcpin:, tcp:, "
                    "serial DEVICE,BAUD); repeatable. Default: udpout:127.0.0.1:14550 and "
                    "udpout:127.0.0.1:14540")
    ap.add_argument("--mavlink-secure", action="append", metavar="URL",
                    help="an endpoint trusted to set up MAVLink signing (SETUP_SIGNING) and "
                    "exempt from it: a cable or a link you trust; repeatable")
    ap.add_argument("--no-mavlink", action="store_true", help="no MAVLink endpoints at all")
    ap.add_argument("--tlog", metavar="FILE", help="record all MAVLink traffic (.tlog)")
    ap.add_argument("--onboard-logs", metavar="DIR",
                    help="record each run (run-NNNN.tlog and .csv, the last 20 runs kept) in "
                    "DIR and serve them to ground stations (MAVLink log download); 'none' or "
                    "absent: off")
    ap.add_argument("--param-file", metavar="FILE",
                    help="user parameter file: loaded over --params, written by PARAM_SET and "
                    "PREFLIGHT_STORAGE (default ~/.local/state/uuv-autopilot/params.parm; "
                    "'none' for no persistence)")
    ap.add_argument("--realtime", type=int, metavar="PRIO",
                    help="run the control loop under SCHED_FIFO at this priority (1-99), as the "
                    "systemd unit does; needs CAP_SYS_NICE (a warning otherwise)")
    ap.add_argument("--mission-file", metavar="FILE",
                    help="where the accepted mission is kept across restarts (default "
                    "~/.local/state/uuv-autopilot/mission.json; 'none' for no persistence)")
    return ap


@stop_during_start_up(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    args: argparse.Namespace = build_parser().parse_args(argv)
    try:
        params = params_from_args(args)
    except (ParamError, ParamFileError) as exc:
        fail(PROG, str(exc))
    onboard = None
    run_tlog = run_csv = None
    if args.onboard_logs and args.onboard_logs != "none":
        try:
            onboard = OnboardLogs(Path(args.onboard_logs))
            run_tlog, run_csv = onboard.start_run()
        except OSError as exc:
            fail(PROG, str(exc))
    bus, listeners = open_can(PROG, args)
    user_file = None if args.param_file == "none" else Path(args.param_file) \
        if args.param_file else default_user_file()
    vehicle = Vehicle(params, args.controller, args.trajectory)
    service = ParamService(params, user_file, vehicle.set_params, vehicle.param_refusal)
    if service.load_error:
        print(f"{PROG}: warning: {service.load_error}", flush=True)
    params = service.params
    vehicle.set_params(params)
    store = None if args.mission_file == "none" else MissionStore(
        Path(args.mission_file) if args.mission_file else default_store_file())
    if store is not None:
        items, warning = store.load()
        if warning:
            print(f"{PROG}: warning: {warning}", flush=True)
        try:
            for item in items:
                check_item(item)
            check_mission(items)
        except MissionError as exc:
            print(f"{PROG}: warning: stored mission refused ({exc}): no mission", flush=True)
            items = []
        vehicle.load_mission(items)
        if items:
            print(f"{PROG}: mission of {len(items)} items restored from {store.path}",
                  flush=True)
    state_dir = store.path.parent if store is not None else \
        user_file.parent if user_file is not None else None
    hold_stop_signals()  # from the run marker on, a stop waits for the loop, which clears it
    marker = RunMarker(state_dir / "run-state") if state_dir is not None else None
    why_started = marker.start() if marker is not None else "started"
    if why_started != "started":
        print(f"{PROG}: {why_started}", flush=True)
        vehicle.events.append(why_started)
    server = None
    if not args.no_mavlink:
        try:
            tlog: Any = _tee(TlogWriter(args.tlog) if args.tlog else None,
                             TlogWriter(str(run_tlog)) if run_tlog else None)
            urls = list(args.mavlink or DEFAULT_URLS)
            secure = frozenset(range(len(urls), len(urls) + len(args.mavlink_secure or [])))
            endpoints = Endpoints(urls + list(args.mavlink_secure or []),
                                  int(params["SYSID_THISMAV"]), tlog=tlog)
        except (EndpointError, OSError) as exc:
            fail(PROG, str(exc))
        server = MavlinkServer(endpoints, vehicle, service, lambda: proc.escs, store,
                               say=lambda m: print(f"{PROG}: {m}", flush=True), secure=secure,
                               signing_file=state_dir / "signing.json" if state_dir else None,
                               onboard_logs=onboard)
        if why_started != "started":
            server.boot_texts.append(why_started)  # to every ground station that connects
    node = CanNode(bus, {int(params["CAN_NODE_AP"])}, fd=args.can_fd, listeners=listeners)
    if args.arm_on_start:
        vehicle.arm_on_first_sample = True
    try:
        log: Any = _tee(CsvLogWriter(args.log, with_sd=True) if args.log else None,
                        CsvLogWriter(str(run_csv), with_sd=True) if run_csv else None)
    except OSError as exc:
        fail(PROG, f"cannot write the log: {exc}")
    proc = AutopilotProcess(params, node, vehicle, log,
                            say=lambda m: print(f"{PROG}: {m}", flush=True), mavlink=server)

    def stop() -> None:
        proc.stop_requested = True

    on_stop_signals(stop)
    if args.dvl and not re.fullmatch(r"\[?[\w.:-]+\]?:\d{1,5}", args.dvl):
        fail(PROG, f"--dvl expects HOST:PORT, got {args.dvl!r}")
    if args.dvl_epoch is not None and not (math.isfinite(args.dvl_epoch) and args.dvl_epoch >= 0):
        fail(PROG, f"--dvl-epoch must be a Unix time >= 0 in seconds, got {args.dvl_epoch:g}")
    proc.start_navigation(args.dvl, args.dvl_epoch)
    if args.realtime is not None:
        if not 1 <= args.realtime <= 99:
            fail(PROG, f"--realtime must be a priority 1 ... 99, got {args.realtime}")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.realtime))
            print(f"{PROG}: control loop under SCHED_FIFO priority {args.realtime}", flush=True)
        except (PermissionError, OSError) as exc:
            print(f"{PROG}: warning: --realtime refused by the system ({exc.strerror}); "
                  "running with normal scheduling", flush=True)
    print(f"{PROG}: node {proc.node_id} on {node.channel}, {args.controller}, trajectory "
          f"{args.trajectory}, {'armed' if vehicle.armed else 'disarmed'}", flush=True)
    try:
        proc.run()
    finally:
        if log is not None:
            log.close()
        if proc.dvl is not None:
            proc.dvl.close()
        node.close()
        if server is not None:
            server.signing.save()  # the timestamp, so a restart never reuses one
            server.ep.close()
        if marker is not None:
            marker.stop(reboot=proc.reboot)
    lat = sorted(proc.latencies)
    latency = (f", control latency p50 {lat[len(lat) // 2] * 1e3:.3f} ms p99 "
               f"{lat[int(len(lat) * 0.99)] * 1e3:.3f} ms max {lat[-1] * 1e3:.3f} ms"
               if lat else "")
    print(f"{PROG}: stopped after {vehicle.samples} navigation samples, "
          f"{proc.commands_sent} commands{latency}", flush=True)
    print(f"{PROG}: CAN isolation: foreign-channel frames {node.foreign}, nodes in our roles "
          f"{node.intruders.summary()}", flush=True)
    if server is not None:
        for line in server.ep.summaries():
            print(f"{PROG}: MAVLink {line}", flush=True)
    if proc.reboot:
        argv_again = [a for a in sys.argv[1:] if a != "--arm-on-start"]
        os.execv(sys.executable, [sys.executable, "-m", "autopilot.process", *argv_again])
    return 0


if __name__ == "__main__":
    sys.exit(main())
