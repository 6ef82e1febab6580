"""The vehicle's MAVLink interface: the server that receives every message and hands it to its
owner, and sends what is due. The owners: ``telemetry.py`` (streams and their rates, built from
the vehicle's status snapshot), ``commands.py`` (COMMAND_LONG / COMMAND_INT),
``setpoints.py`` (GUIDED setpoints and pilot input), ``params.py``, ``mission_protocol.py``,
``signing.py``, ``log_transfer.py``. Here: the heartbeat, the ground station's identity,
STATUSTEXT, the parameter messages, mode requests, TIMESYNC and the local origin.

Time fields carry the vehicle's time (``telemetry.py``); stream scheduling, retries and timeouts
on the link are wall clock (docs/stack-and-can.md, "Clock").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autopilot.links.mavlink.commands import Commands
from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import Origin as Sender
from autopilot.links.mavlink.endpoints import mavlink as m
from autopilot.links.mavlink.log_transfer import LogTransfer
from autopilot.links.mavlink.mission_protocol import MissionProtocol
from autopilot.links.mavlink.params import ParamService, decode_id
from autopilot.links.mavlink.position_inputs import PositionInputs
from autopilot.links.mavlink.rc_input import RcInput
from autopilot.links.mavlink.setpoints import Setpoints
from autopilot.links.mavlink.signing import Signing
from autopilot.links.mavlink.telemetry import Telemetry
from autopilot.links.mission_file import MissionStore
from autopilot.links.onboard_logs import OnboardLogs
from autopilot.vehicle.modes import Mode, ModeRequestError, decode_set_mode
from autopilot.vehicle.surface import VehicleSurface


class MavlinkServer:
    def __init__(self, endpoints: Endpoints, vehicle: VehicleSurface, params: ParamService,
                 esc_status: Callable[[], dict[int, Any]], store: MissionStore | None = None,
                 say: Callable[[str], None] = print, secure: frozenset[int] = frozenset(),
                 signing_file: Path | None = None, onboard_logs: OnboardLogs | None = None
                 ) -> None:
        """``secure``: indexes of the endpoints that may set up signing."""
        self.ep = endpoints
        self.vehicle = vehicle
        self.params = params
        self.say = say
        self.sysid = int(params.params["SYSID_THISMAV"])
        self._next_heartbeat = 0.0
        self._param_next = 0.0
        self.rc = RcInput()
        self.intended_mode: Mode | None = None  # last mode a ground station asked for
        self.gcs_heartbeat_wall: float | None = None
        self.boot_texts: list[str] = []  # said to each ground station when it first appears
        self._gcs_seen: set[tuple[int, int]] = set()
        self._gcs_ignored: set[int] = set()
        self.handled = 0
        self.refused = 0
        self._refusal_said: dict[str, float] = {}
        self._text_id = 0
        self.telemetry = Telemetry(esc_status, lambda: self.params.params["THR_MAX"], self.rc,
                                   say)
        self.missions = MissionProtocol(endpoints, vehicle, store, self.statustext)
        self.commands = Commands(endpoints, vehicle, params, self.missions, self.telemetry,
                                 self._set_mode, lambda: self.sysid, lambda: self.intended_mode,
                                 self.statustext)
        self.setpoints = Setpoints(vehicle, self.rc, lambda: self.sysid, self.vehicle_time)
        self.positions = PositionInputs(vehicle, self.statustext)
        self.signing = Signing(endpoints, set(secure), signing_file, self.statustext, say)
        self.logs = LogTransfer(endpoints, onboard_logs, lambda: self.sysid, self.statustext)
        self._handlers: dict[str, Callable[[Any, Sender], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "COMMAND_LONG": self.commands.on_command,
            "COMMAND_INT": self.commands.on_command,
            "SET_MODE": self._on_set_mode,
            "REQUEST_DATA_STREAM": self._on_request_data_stream,
            "TIMESYNC": self._on_timesync,
            "SET_GPS_GLOBAL_ORIGIN": self._on_set_gps_global_origin,
            "SETUP_SIGNING": self.signing.on_setup_signing,
            **self.setpoints.handlers,
            **self.positions.handlers,
            **self.missions.handlers,
            **self.logs.handlers,
        }

    @property
    def reboot_requested(self) -> bool:
        return self.commands.reboot_requested

    # -- time -------------------------------------------------------------------------------
    def vehicle_time(self) -> float:
        s = self.vehicle.last_sample
        return self.telemetry.vehicle_time(t=None if s is None else s.t)

    def time_boot_ms(self) -> int:
        return int(self.vehicle_time() * 1000) & 0xFFFFFFFF

    # -- incoming ---------------------------------------------------------------------------
    def handle(self, msg: Any, sender: Sender) -> None:
        handler = self._handlers.get(msg.get_type())
        if handler is None:
            return
        target = getattr(msg, "target_system", None)
        if target is not None and target not in (0, self.sysid):
            return
        comp = getattr(msg, "target_component", None)
        if comp is not None and comp not in (0, 1) and msg.get_type() != "MANUAL_CONTROL":
            return
        self.handled += 1
        try:
            handler(msg, sender)
        except (ValueError, OverflowError, TypeError) as exc:  # absurd field values
            self.refused += 1
            kind = msg.get_type()
            now = time.monotonic()
            if now - self._refusal_said.get(kind, -math.inf) >= 1.0:  # at most 1/s per type
                self._refusal_said[kind] = now
                self.statustext(f"{kind} refused: {exc}", m.MAV_SEVERITY_WARNING)

    def statustext(self, text: str, severity: int = m.MAV_SEVERITY_INFO,
                   to: Sender | None = None) -> None:
        """STATUSTEXT; longer than 50 characters: MAVLink 2 chunks (same id, chunk_seq)."""
        raw = text.encode("ascii", "replace")[:200]
        chunks = [raw[i:i + 50] for i in range(0, len(raw), 50)] or [b""]
        if len(chunks) > 1 and len(chunks[-1]) == 50:
            chunks.append(b"")  # a final short chunk tells the receiver the text is complete
        text_id = 0
        if len(chunks) > 1:
            self._text_id = self._text_id % 65535 + 1
            text_id = self._text_id
        for seq, chunk in enumerate(chunks):
            msg = m.MAVLink_statustext_message(severity, chunk, text_id, seq)
            if to is None:
                self.ep.broadcast(msg)
            else:
                self.ep.reply(to, msg)

    def _on_heartbeat(self, msg: Any, sender: Sender) -> None:
        """The operator's ground station is system MAV_GCS_SYSID, whatever its MAV_TYPE (an
        operator driving through mavros sends ONBOARD_CONTROLLER), as ArduPilot's parameter of
        that name; 0 keeps the older rule, any MAV_TYPE_GCS. A MAV_TYPE_GCS system that does
        not count is said once, so a ground station on another system ID is not a surprise."""
        sysid = msg.get_srcSystem()
        mine = int(self.params.params["MAV_GCS_SYSID"])
        gcs_type = msg.type == m.MAV_TYPE_GCS
        if (sysid == mine) if mine else gcs_type:
            self.gcs_heartbeat_wall = time.monotonic()
            self.vehicle.on_gcs_heartbeat(self.gcs_heartbeat_wall)
        elif gcs_type and sysid not in self._gcs_ignored:
            self._gcs_ignored.add(sysid)
            text = (f"GCS system {sysid} heard, MAV_GCS_SYSID is {mine}: its heartbeats do "
                    "not keep the GCS failsafe quiet")
            self.say(text)
            self.statustext(text, m.MAV_SEVERITY_NOTICE, sender)
        if gcs_type:
            who = (sysid, msg.get_srcComponent())
            if who not in self._gcs_seen:
                self._gcs_seen.add(who)
                for text in self.boot_texts:
                    self.statustext(text, m.MAV_SEVERITY_WARNING, sender)

    # -- parameters -------------------------------------------------------------------------
    def _on_param_request_list(self, msg: Any, sender: Sender) -> None:
        self.params.request_list()

    def _on_param_request_read(self, msg: Any, sender: Sender) -> None:
        name = self.params.lookup(decode_id(msg.param_id), msg.param_index)
        if name is None:
            self.statustext(f"PARAM_REQUEST_READ: no parameter "
                            f"{decode_id(msg.param_id) or msg.param_index!r}",
                            m.MAV_SEVERITY_WARNING, sender)
            return
        self.ep.reply(sender, self.params.value_msg(name))

    def _on_param_set(self, msg: Any, sender: Sender) -> None:
        name = decode_id(msg.param_id)
        why = self.params.set(name, float(msg.param_value))
        if why is not None:
            self.statustext(f"PARAM_SET {why}", m.MAV_SEVERITY_WARNING, sender)
            if name not in self.params.index:
                return
        if name == "SYSID_THISMAV":
            self.sysid = int(self.params.params[name])
            self.ep.set_sysid(self.sysid)
        self.ep.broadcast(self.params.value_msg(name))

    def _on_request_data_stream(self, msg: Any, sender: Sender) -> None:
        self.telemetry.request_data_stream(msg.req_stream_id, msg.req_message_rate,
                                           bool(msg.start_stop))

    def _on_set_mode(self, msg: Any, sender: Sender) -> None:
        try:
            mode = decode_set_mode(int(msg.custom_mode))
        except ModeRequestError as exc:
            self.statustext(f"Mode: {exc}", m.MAV_SEVERITY_WARNING, sender)
            return
        why = self._set_mode(mode)
        if why is not None:
            self.statustext(f"Mode: {why}", m.MAV_SEVERITY_WARNING, sender)

    def _set_mode(self, mode: Mode | str) -> str | None:
        """A mode change a ground station asked for: CURRENT_MODE's intended mode."""
        why = self.vehicle.set_mode(mode)
        if why is None:
            self.intended_mode = self.vehicle.mode
        return why

    def _on_timesync(self, msg: Any, sender: Sender) -> None:
        if msg.tc1 == 0:
            self.ep.reply(sender, m.MAVLink_timesync_message(int(self.vehicle_time() * 1e9),
                                                             msg.ts1))

    def _on_set_gps_global_origin(self, msg: Any, sender: Sender) -> None:
        """The local NED origin (degE7, mm): stored as NAV_ORIGIN_*; refused while armed."""
        if self.vehicle.armed:
            self.statustext("SET_GPS_GLOBAL_ORIGIN refused: disarm first (the local frame "
                            "would jump)", m.MAV_SEVERITY_WARNING, sender)
            return
        values = {"NAV_ORIGIN_LAT": msg.latitude * 1e-7, "NAV_ORIGIN_LON": msg.longitude * 1e-7,
                  "NAV_ORIGIN_ALT": msg.altitude * 1e-3}
        why = self.params.set_many(values)
        if why is not None:
            self.statustext(f"SET_GPS_GLOBAL_ORIGIN refused: {why}", m.MAV_SEVERITY_WARNING,
                            sender)
            return
        st = self.vehicle.status()
        self.ep.broadcast(self.telemetry.gps_global_origin(st))
        self.ep.broadcast(self.telemetry.home_position(st))

    # -- outgoing ---------------------------------------------------------------------------
    def service(self, wall: float) -> None:
        """Heartbeat, due streams, paced parameter list; call often (every loop turn)."""
        beat = wall >= self._next_heartbeat
        names = self.telemetry.due(wall, self.vehicle.mode)
        if beat or names:  # the snapshot only when something is to be sent (a few per 10 ms)
            st = self.vehicle.status()
            if beat:
                self.ep.broadcast(self.telemetry.heartbeat(st))
                self._next_heartbeat = wall + 1.0
            for msg in self.telemetry.messages(names, st, self.intended_mode):
                self.ep.broadcast(msg)
        self.missions.service(wall)
        self.signing.service(wall)
        self.logs.service()
        if wall >= self._param_next:
            for name in self.params.next_batch():
                self.ep.broadcast(self.params.value_msg(name))
            self._param_next = wall + 0.01
