"""COMMAND_LONG and COMMAND_INT: what each command does, with ArduSub's semantics where it
has them, answered with COMMAND_ACK to the sender and, when refused, a STATUSTEXT saying why.
The accessories' commands are in ``accessory_commands.py``; the mission commands in
``mission_protocol.py``."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from autopilot.core.geodesy import ned_from_geodetic
from autopilot.links.mavlink.accessory_commands import ACCESSORY_COMMANDS, accessory_command
from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import Origin as Sender
from autopilot.links.mavlink.mission_protocol import MissionProtocol
from autopilot.links.mavlink.params import ParamService
from autopilot.links.mavlink.standard_modes import BY_STANDARD, available_modes
from autopilot.links.mavlink.standard_modes import monitor as modes_monitor
from autopilot.links.mavlink.telemetry import Telemetry
from autopilot.vehicle.guided_commands import NO_NAVIGATION
from autopilot.vehicle.modes import Mode, ModeRequestError, decode_do_set_mode
from autopilot.vehicle.surface import VehicleSurface
from autopilot.vehicle.vehicle import ARM_FORCE_MAGIC

INT32_MAX = 2**31 - 1  # COMMAND_INT x, y: not set
RELATIVE_FRAMES = (m.MAV_FRAME_GLOBAL_RELATIVE_ALT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


class Commands:
    def __init__(self, ep: Endpoints, vehicle: VehicleSurface, params: ParamService,
                 missions: MissionProtocol, telemetry: Telemetry,
                 set_mode: Callable[[Mode | str], str | None], sysid: Callable[[], int],
                 intended_mode: Callable[[], Mode | None],
                 statustext: Callable[..., None]) -> None:
        """``set_mode``: a mode change a ground station asked for (the server records it for
        CURRENT_MODE's intended mode)."""
        self.ep = ep
        self.vehicle = vehicle
        self.params = params
        self.missions = missions
        self.telemetry = telemetry
        self.set_mode = set_mode
        self.sysid = sysid
        self.intended_mode = intended_mode
        self.statustext = statustext
        self.reboot_requested = False

    def on_command(self, msg: Any, sender: Sender) -> None:
        cmd = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_type() == "COMMAND_INT":
            p += [msg.x, msg.y, msg.z]
        else:
            p += [msg.param5, msg.param6, msg.param7]
        result, why = self._command(cmd, p, msg, sender)
        self.ep.reply(sender, m.MAVLink_command_ack_message(
            cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if why:
            self.statustext(why, m.MAV_SEVERITY_WARNING, sender)

    def _command(self, cmd: int, p: list[float], msg: Any, sender: Sender
                 ) -> tuple[int, str | None]:
        v = self.vehicle
        ok, denied = m.MAV_RESULT_ACCEPTED, m.MAV_RESULT_DENIED
        if cmd == m.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] == 1:
                why = v.arm(force=p[1] == ARM_FORCE_MAGIC)
                return (ok, None) if why is None else (denied, f"Arm: {why}")
            if p[0] == 0:
                v.disarm("command")
                return ok, None
            return m.MAV_RESULT_DENIED, f"Arm: param1 {p[0]} is neither 0 nor 1"
        if cmd == m.MAV_CMD_DO_SET_MODE:
            try:
                mode = decode_do_set_mode(p[1], p[2])
            except ModeRequestError as exc:
                return denied, f"Mode: {exc}"
            why = self.set_mode(mode)
            return (ok, None) if why is None else (denied, f"Mode: {why}")
        if cmd == m.MAV_CMD_DO_SET_STANDARD_MODE:
            std = int(p[0]) if p[0] == p[0] and float(p[0]).is_integer() else -1
            if std not in BY_STANDARD:
                return m.MAV_RESULT_FAILED, f"Mode: standard mode {p[0]:g} is not supported"
            why = self.set_mode(BY_STANDARD[std])
            return (ok, None) if why is None else (denied, f"Mode: {why}")
        if cmd in (m.MAV_CMD_NAV_LAND, m.MAV_CMD_NAV_LOITER_UNLIM):  # ArduSub: SURFACE, POSHOLD
            mode = Mode.SURFACE if cmd == m.MAV_CMD_NAV_LAND else Mode.POSHOLD
            why = self.set_mode(mode)
            return (ok, None) if why is None else (denied, f"{mode.name}: {why}")
        if cmd == m.MAV_CMD_CONDITION_YAW:  # as ArduSub: FAILED for fields out of range
            if not (0.0 <= p[0] <= 360.0 and p[3] in (0.0, 1.0) and p[2] == p[2]):
                return m.MAV_RESULT_FAILED, f"CONDITION_YAW: angle {p[0]:g} (0 ... 360) or " \
                    f"relative {p[3]:g} (0 or 1) not valid"
            why = v.guided_yaw(p[0], p[2], p[3] == 1.0)
            return (ok, None) if why is None else (denied, f"CONDITION_YAW: {why}")
        if cmd == m.MAV_CMD_DO_CHANGE_SPEED:
            if p[1] == -1 or p[1] != p[1]:  # -1 (or unset): no change
                return ok, None
            why = v.change_speed(p[1])
            return (ok, None) if why is None else (m.MAV_RESULT_FAILED, f"Speed: {why}")
        if cmd == m.MAV_CMD_DO_PAUSE_CONTINUE:
            if p[0] not in (0.0, 1.0):
                return denied, f"Pause: param1 {p[0]:g} is neither 0 (pause) nor 1 (continue)"
            why = v.pause(p[0] == 0.0)
            return (ok, None) if why is None else (denied, f"Pause: {why}")
        if cmd == m.MAV_CMD_DO_SET_HOME:
            return self._set_home(p, msg)
        if cmd in ACCESSORY_COMMANDS:
            return accessory_command(v, cmd, p, time.monotonic())
        if cmd == m.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            why = v.return_to_launch()
            return (ok, None) if why is None else (denied, f"RTL: {why}")
        if cmd == m.MAV_CMD_DO_REPOSITION:
            return self._reposition(p, msg)
        if cmd == m.MAV_CMD_MISSION_START:
            return self.missions.start(p[0])
        if cmd == m.MAV_CMD_DO_SET_MISSION_CURRENT:
            return self.missions.set_current(p[0], p[1])
        if cmd == m.MAV_CMD_REQUEST_MESSAGE:
            if not (p[0] == p[0] and abs(p[0]) < 2**24):
                return denied, f"Request: message id {p[0]} is not valid"
            return self._request_message(int(p[0]), p[1], sender)
        if cmd == m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self.ep.reply(sender, self.telemetry.autopilot_version(self.sysid()))
            return ok, None
        if cmd == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self.telemetry.set_interval(int(p[0]), p[1])
        if cmd == m.MAV_CMD_GET_HOME_POSITION:
            self.ep.reply(sender, self.telemetry.home_position(v.status()))
            return ok, None
        if cmd == m.MAV_CMD_PREFLIGHT_STORAGE:
            action = int(p[0]) if p[0] == p[0] else -1
            if action not in (0, 1, 2):
                return denied, f"Storage: param1 {p[0]} is not 0, 1 or 2"
            why = (self.params.reload, self.params.save, self.params.reset)[action]()
            return (ok, None) if why is None else (m.MAV_RESULT_FAILED, f"Storage: {why}")
        if cmd == m.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if v.armed:
                return denied, "Reboot: disarm first"
            if p[0] in (1, 3):
                self.reboot_requested = True
                return ok, None
            return m.MAV_RESULT_UNSUPPORTED, None
        return m.MAV_RESULT_UNSUPPORTED, None

    def _reposition(self, p: list[float], msg: Any) -> tuple[int, str | None]:
        """DO_REPOSITION (``Vehicle.reposition``): the message decoded. COMMAND_INT: lat/lon in
        degE7 (INT32_MAX = keep), the altitude in the message's frame (relative frames from
        the surface, as mission items; MAV_FRAME_GLOBAL AMSL); COMMAND_LONG: degrees and
        AMSL."""
        lat, lon, alt = p[4], p[5], p[6]
        relative = False
        if msg.get_type() == "COMMAND_INT":
            lat, lon = (math.nan if c == INT32_MAX else c * 1e-7 for c in (lat, lon))
            if msg.frame in RELATIVE_FRAMES:
                relative = True
            elif msg.frame not in (m.MAV_FRAME_GLOBAL, m.MAV_FRAME_GLOBAL_INT):
                return m.MAV_RESULT_DENIED, f"Reposition: frame {msg.frame} not supported " \
                    "(global, AMSL or relative)"
        why = self.vehicle.reposition(lat, lon, alt, relative, p[3])
        if why is None:
            return m.MAV_RESULT_ACCEPTED, None
        result = m.MAV_RESULT_TEMPORARILY_REJECTED if why == NO_NAVIGATION else \
            m.MAV_RESULT_DENIED
        return result, f"Reposition: {why}"

    def _set_home(self, p: list[float], msg: Any) -> tuple[int, str | None]:
        """DO_SET_HOME: param1 1 = here, else lat/lon/alt (AMSL; COMMAND_INT: degE7 and the
        message's frame, relative frames from the origin's altitude)."""
        v = self.vehicle
        if p[0] == 1:
            why = v.set_home()
        else:
            lat, lon, alt = p[4], p[5], p[6]
            if msg.get_type() == "COMMAND_INT":
                lat, lon = lat * 1e-7, lon * 1e-7
                if msg.frame in RELATIVE_FRAMES:  # from the surface, as mission items
                    alt += v.origin.alt
            if not (all(math.isfinite(x) for x in (lat, lon, alt)) and abs(lat) <= 90
                    and abs(lon) <= 180):
                return m.MAV_RESULT_DENIED, f"Home: lat/lon/alt {lat:g}/{lon:g}/{alt:g} not valid"
            x, y, _ = ned_from_geodetic(v.origin, math.radians(lat), math.radians(lon), 0.0)
            z = v.origin.alt - alt
            why = v.reachable(x, y, z)
            if why is None:
                why = v.set_home(np.array([x, y, z]))
        if why is not None:
            return m.MAV_RESULT_DENIED, f"Home: {why}"
        self.ep.broadcast(self.telemetry.home_position(v.status()))
        return m.MAV_RESULT_ACCEPTED, None

    def _request_message(self, msg_id: int, param2: float, sender: Sender
                         ) -> tuple[int, str | None]:
        if msg_id == m.MAVLINK_MSG_ID_AVAILABLE_MODES:
            index = int(param2) if param2 == param2 and float(param2).is_integer() else -1
            modes = available_modes(index)
            if modes is None:
                return m.MAV_RESULT_DENIED, f"Request: no mode with index {param2:g}"
            for out in modes:
                self.ep.reply(sender, out)
            return m.MAV_RESULT_ACCEPTED, None
        tm, st = self.telemetry, self.vehicle.status()
        builders: dict[int, Callable[[], Any]] = {
            m.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda: tm.autopilot_version(self.sysid()),
            m.MAVLINK_MSG_ID_HOME_POSITION: lambda: tm.home_position(st),
            m.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: lambda: tm.gps_global_origin(st),
            m.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR: modes_monitor,
        }
        name = m.mavlink_map[msg_id].msgname if msg_id in m.mavlink_map else None
        if msg_id in builders:
            self.ep.reply(sender, builders[msg_id]())
            return m.MAV_RESULT_ACCEPTED, None
        if name in tm.intervals:
            for out in tm.build(name, st, self.intended_mode()):
                self.ep.reply(sender, out)
            return m.MAV_RESULT_ACCEPTED, None
        return m.MAV_RESULT_UNSUPPORTED, None
