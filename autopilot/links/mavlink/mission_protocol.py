"""The MAVLink mission microservice, vehicle side (https://mavlink.io/en/services/mission.html).

* Upload: MISSION_COUNT -> the vehicle pulls every item with MISSION_REQUEST_INT (never the
  legacy MISSION_REQUEST), in order. An item other than the one requested (a duplicate, or
  one sent out of order) is not taken: the vehicle requests the expected one again. No answer
  for ITEM_TIMEOUT: requested again, up to RETRIES times, then the upload fails. Each item is
  checked as it arrives, the whole mission at the end; only then does it replace the old one,
  which a failed, cancelled or refused upload leaves untouched (MISSION_ACK with the result,
  and a STATUSTEXT naming the item). A count of 0 clears the mission.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT; each MISSION_REQUEST_INT or legacy
  MISSION_REQUEST is answered with MISSION_ITEM_INT. Stateless on the vehicle side.
* MISSION_CLEAR_ALL, MISSION_SET_CURRENT; MISSION_CURRENT at 1 Hz and on every change,
  MISSION_ITEM_REACHED for every item reached.
* Fence and rally points are not supported: a list has count 0, an upload gets
  MAV_MISSION_UNSUPPORTED, so ground stations finish their connect sequence.

The accepted mission is written to the ``MissionStore`` before it is acknowledged. Timers are
wall clock (link level, docs/stack-and-can.md, "Clock").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from autopilot.core import mission as mi
from autopilot.core.mission import MissionError, MissionItem
from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import Origin as Sender
from autopilot.links.mavlink.endpoints import mavlink as m
from autopilot.links.mission_file import MissionStore
from autopilot.vehicle.mission_runner import NO_MISSION
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.surface import VehicleSurface

ITEM_TIMEOUT = 1.5  # s wall: the mission protocol's default timeout per request
RETRIES = 5
MISSION = m.MAV_MISSION_TYPE_MISSION
CURRENT_PERIOD = 1.0  # s: MISSION_CURRENT stream


@dataclass
class Upload:
    partner: tuple[int, int]
    sender: Sender
    count: int
    items: list[MissionItem] = field(default_factory=list)
    deadline: float = 0.0
    retries: int = 0

    @property
    def expected(self) -> int:
        return len(self.items)


def item_from_message(msg: Any) -> MissionItem:
    """MISSION_ITEM_INT as it is; legacy MISSION_ITEM: float x/y converted to the INT form."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        scale = 1e7 if msg.frame in mi.GLOBAL_FRAMES else \
            mi.LOCAL_SCALE if msg.frame == mi.FRAME_LOCAL_NED else 1.0
        if not (math.isfinite(x) and math.isfinite(y)):
            raise MissionError(msg.seq, mi.INVALID_PARAM[4], "x/y not finite")
        x, y = int(round(x * scale)), int(round(y * scale))
        if not (-2**31 <= x < 2**31 and -2**31 <= y < 2**31):
            raise MissionError(msg.seq, mi.INVALID_PARAM[4], "x/y out of range")
    return MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                       float(msg.param1), float(msg.param2), float(msg.param3),
                       float(msg.param4), int(x), int(y), float(msg.z))


class MissionProtocol:
    def __init__(self, ep: Endpoints, vehicle: VehicleSurface, store: MissionStore | None,
                 statustext: Callable[..., None]) -> None:
        self.ep = ep
        self.vehicle = vehicle
        self.store = store
        self.statustext = statustext
        self.upload: Upload | None = None
        self._last_done: tuple[tuple[int, int], int, float] | None = None  # partner, count, wall
        self._current_next = 0.0
        self._current_sent: tuple[int, int, int, int] | None = None
        self.handlers: dict[str, Callable[[Any, Sender], None]] = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
        }

    @property
    def items(self) -> list[MissionItem]:
        return self.vehicle.mission.items

    # -- helpers ------------------------------------------------------------------------------
    def _ack(self, to: Sender, partner: tuple[int, int], result: int,
             mission_type: int = MISSION) -> None:
        self.ep.reply(to, m.MAVLink_mission_ack_message(partner[0], partner[1], result,
                                                        mission_type))

    def _request(self, up: Upload, wall: float) -> None:
        self.ep.reply(up.sender, m.MAVLink_mission_request_int_message(
            up.partner[0], up.partner[1], up.expected, MISSION))
        up.deadline = wall + ITEM_TIMEOUT

    def _fail(self, up: Upload, result: int, why: str) -> None:
        self._ack(up.sender, up.partner, result)
        self.statustext(f"Mission upload failed: {why}; previous mission kept",
                        m.MAV_SEVERITY_WARNING)
        self.upload = None

    def _save(self, items: list[MissionItem]) -> str | None:
        if self.store is None:
            return None
        try:
            self.store.save(items)
        except OSError as exc:
            return f"cannot store the mission ({exc.strerror or exc})"
        return None

    def _commit(self, items: list[MissionItem]) -> str | None:
        why = self._save(items)
        if why is None:
            self.vehicle.load_mission(items)
            self._current_sent = None
        return why

    # -- upload -------------------------------------------------------------------------------
    def _on_count(self, msg: Any, sender: Sender) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype != MISSION:
            self._ack(sender, partner, m.MAV_MISSION_UNSUPPORTED, mtype)
            return
        up = self.upload
        wall = time.monotonic()
        if up is not None and up.partner != partner:
            self._ack(sender, partner, m.MAV_MISSION_DENIED)
            self.statustext(f"Mission upload refused: busy with an upload from system "
                            f"{up.partner[0]}", m.MAV_SEVERITY_WARNING)
            return
        if msg.count > mi.MAX_ITEMS:
            self.upload = None
            self._ack(sender, partner, m.MAV_MISSION_NO_SPACE)
            self.statustext(f"Mission upload refused: {msg.count} items, at most "
                            f"{mi.MAX_ITEMS}; previous mission kept", m.MAV_SEVERITY_WARNING)
            return
        if msg.count == 0:  # an empty upload clears the mission
            self.upload = None
            why = self._commit([])
            self._ack(sender, partner, m.MAV_MISSION_ERROR if why else m.MAV_MISSION_ACCEPTED)
            self.statustext(why or "Mission cleared", m.MAV_SEVERITY_INFO)
            return
        self.upload = Upload(partner, sender, msg.count)  # a new COUNT restarts the upload
        self._request(self.upload, wall)

    def _on_item(self, msg: Any, sender: Sender) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self.upload
        if msg.mission_type != MISSION:
            return
        if up is None or up.partner != partner:
            done = self._last_done
            if done is not None and done[0] == partner and msg.seq == done[1] - 1 \
                    and time.monotonic() - done[2] < 10 * ITEM_TIMEOUT:
                self._ack(sender, partner, m.MAV_MISSION_ACCEPTED)  # our ACK was lost
            return
        wall = time.monotonic()
        if msg.seq != up.expected:  # duplicate or out of order: ask for the right one
            self._request(up, wall)
            return
        try:
            item = item_from_message(msg)
            if not (up.expected == 0 and self.vehicle.mission.settings.item0_home):
                mi.check_item(item)
                mi.check_position(item, self.vehicle.origin,
                                  self.vehicle.params["MIS_MAX_DIST"])
        except MissionError as exc:
            self._fail(up, exc.result, str(exc))
            return
        up.items.append(item)
        up.retries = 0
        if up.expected < up.count:
            self._request(up, wall)
            return
        try:
            mi.check_mission(up.items)
        except MissionError as exc:
            self._fail(up, exc.result, str(exc))
            return
        why = self._commit(up.items)
        if why is not None:
            self._fail(up, m.MAV_MISSION_ERROR, why)
            return
        self._ack(up.sender, up.partner, m.MAV_MISSION_ACCEPTED)
        self.statustext(f"Mission accepted: {up.count} items", m.MAV_SEVERITY_INFO)
        self._last_done = (partner, up.count, wall)
        self.upload = None

    def _on_ack(self, msg: Any, sender: Sender) -> None:
        up = self.upload
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if up is not None and up.partner == partner and msg.mission_type == MISSION:
            self.upload = None  # the ground station cancelled the upload
            self.statustext(f"Mission upload cancelled by the ground station at item "
                            f"{up.expected} of {up.count}; previous mission kept",
                            m.MAV_SEVERITY_WARNING)

    # -- download, clear, current -------------------------------------------------------------
    def _on_request_list(self, msg: Any, sender: Sender) -> None:
        mtype = msg.mission_type
        count = len(self.items) if mtype == MISSION else 0
        self.ep.reply(sender, m.MAVLink_mission_count_message(
            msg.get_srcSystem(), msg.get_srcComponent(), count, mtype))

    def _on_request(self, msg: Any, sender: Sender) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        items = self.items if mtype == MISSION else []
        if not 0 <= msg.seq < len(items):
            self._ack(sender, partner, m.MAV_MISSION_INVALID_SEQUENCE, mtype)
            self.statustext(f"Mission download: no item {msg.seq} (mission has {len(items)})",
                            m.MAV_SEVERITY_WARNING)
            return
        it = items[msg.seq]
        self.ep.reply(sender, m.MAVLink_mission_item_int_message(
            partner[0], partner[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, MISSION))

    def _on_clear_all(self, msg: Any, sender: Sender) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype in (MISSION, m.MAV_MISSION_TYPE_ALL):
            why = self._commit([])
            if why is not None:
                self._ack(sender, partner, m.MAV_MISSION_ERROR, mtype)
                self.statustext(f"Mission clear failed: {why}", m.MAV_SEVERITY_WARNING)
                return
            self.statustext("Mission cleared", m.MAV_SEVERITY_INFO)
        self._ack(sender, partner, m.MAV_MISSION_ACCEPTED, mtype)

    def _on_set_current(self, msg: Any, sender: Sender) -> None:
        why = self.vehicle.mission.set_current(msg.seq)
        if why is not None:
            self.statustext(f"Mission set current: {why}", m.MAV_SEVERITY_WARNING)
        self._send_current()

    def set_current(self, seq: float, reset: float) -> tuple[int, str | None]:
        """MAV_CMD_DO_SET_MISSION_CURRENT: (MAV_RESULT, reason)."""
        if not (seq == seq and seq == int(seq)):
            return m.MAV_RESULT_DENIED, f"Mission: item {seq} is not an item number"
        why = self.vehicle.mission.set_current(int(seq), reset_jumps=reset == 1)
        if why is not None:
            return m.MAV_RESULT_DENIED, f"Mission: {why}"
        self._send_current()
        return m.MAV_RESULT_ACCEPTED, None

    def start(self, first: float) -> tuple[int, str | None]:
        """MAV_CMD_MISSION_START: AUTO from ``first`` (0 or NaN: the mission's first item)."""
        runner = self.vehicle.mission
        seq = runner.first if first != first or first <= 0 else int(first)
        why = self.vehicle.start_mission(seq)
        if why is not None:
            return m.MAV_RESULT_DENIED, f"Mission start: {why}"
        return m.MAV_RESULT_ACCEPTED, None

    def _current_msg(self) -> Any:
        r = self.vehicle.mission
        total = len(r.items) - (1 if r.settings.item0_home and r.items else 0)
        state = r.state
        if state == NO_MISSION:
            total = 65535
        mode = 1 if self.vehicle.mode == Mode.AUTO else 2 if r.items else 0
        return m.MAVLink_mission_current_message(r.current if r.items else 0, total, state,
                                                 mode)

    def _send_current(self) -> None:
        msg = self._current_msg()
        self._current_sent = (msg.seq, msg.total, msg.mission_state, msg.mission_mode)
        self.ep.broadcast(msg)

    # -- periodic -----------------------------------------------------------------------------
    def service(self, wall: float) -> None:
        up = self.upload
        if up is not None and wall >= up.deadline:
            if up.retries < RETRIES:
                up.retries += 1
                self._request(up, wall)
            else:
                self._fail(up, m.MAV_MISSION_OPERATION_CANCELLED,
                           f"no item {up.expected} of {up.count} after {RETRIES + 1} requests")
        for seq in self.vehicle.mission.take_reached():
            self.ep.broadcast(m.MAVLink_mission_item_reached_message(seq))
        msg = self._current_msg()
        now = (msg.seq, msg.total, msg.mission_state, msg.mission_mode)
        if wall >= self._current_next or now != self._current_sent:
            self._current_next = wall + CURRENT_PERIOD
            self._send_current()
