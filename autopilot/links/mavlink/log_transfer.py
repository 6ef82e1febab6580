"""Onboard log download over MAVLink, as ArduPilot serves its logs (MAVProxy ``log list`` /
``log download``, QGroundControl's log page):

* LOG_REQUEST_LIST(start, end) -> one LOG_ENTRY per log in [start, end] (start 0 = the first),
  or a single entry with ``num_logs`` 0 when there are none.
* LOG_REQUEST_DATA(id, ofs, count) -> LOG_DATA chunks of 90 bytes from ``ofs`` up to
  ``ofs + count`` (0xFFFFFFFF: the end of the file); the chunk that reaches the end is short,
  or an empty one follows when the file ends on a chunk boundary, so the client knows it has
  it all. A new request replaces the one being served; LOG_REQUEST_END stops it.
* LOG_ERASE deletes every log but the current run's.

Chunks go out ``BURST`` per service call (the loop calls it every few milliseconds), so a
download never holds up a control step; a client re-requests what its socket dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import Origin as Sender
from autopilot.links.mavlink.endpoints import mavlink as m
from autopilot.links.onboard_logs import OnboardLogs

CHUNK = 90  # LOG_DATA payload
BURST = 8  # LOG_DATA per service call


class LogTransfer:
    def __init__(self, ep: Endpoints, logs: OnboardLogs | None, sysid: Callable[[], int],
                 statustext: Callable[..., None]) -> None:
        self.ep = ep
        self.logs = logs
        self.sysid = sysid
        self.statustext = statustext
        # to, log id, file, next offset, end of the request, file size
        self._send: tuple[Sender, int, Any, int, int, int] | None = None
        self.handlers: dict[str, Callable[[Any, Sender], None]] = {
            "LOG_REQUEST_LIST": self._on_list,
            "LOG_REQUEST_DATA": self._on_data,
            "LOG_ERASE": self._on_erase,
            "LOG_REQUEST_END": self._on_end,
        }

    def _ours(self, msg: Any) -> bool:
        return bool(msg.target_system in (0, self.sysid()))

    def _on_list(self, msg: Any, sender: Sender) -> None:
        if not self._ours(msg):
            return
        entries = self.logs.entries() if self.logs is not None else []
        if not entries:
            self.ep.reply(sender, m.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            return
        n = len(entries)
        first, last = max(1, msg.start), min(n, msg.end)
        for e in entries[first - 1:last]:
            self.ep.reply(sender, m.MAVLink_log_entry_message(e.id, n, n, e.time_utc, e.size))

    def _on_data(self, msg: Any, sender: Sender) -> None:
        if not self._ours(msg):
            return
        self._stop()
        entries = self.logs.entries() if self.logs is not None else []
        if not 1 <= msg.id <= len(entries):
            self.statustext(f"LOG_REQUEST_DATA: no log {msg.id} (there are {len(entries)})",
                            m.MAV_SEVERITY_WARNING, sender)
            return
        e = entries[msg.id - 1]
        try:
            fh = open(e.path, "rb")  # noqa: SIM115 (kept open while the chunks go out)
        except OSError as exc:
            self.statustext(f"LOG_REQUEST_DATA: log {msg.id} unreadable: {exc.strerror}",
                            m.MAV_SEVERITY_WARNING, sender)
            return
        end = e.size if msg.count == 0xFFFFFFFF else min(e.size, msg.ofs + msg.count)
        self._send = (sender, e.id, fh, min(msg.ofs, e.size), end, e.size)

    def _on_erase(self, msg: Any, sender: Sender) -> None:
        if not self._ours(msg) or self.logs is None:
            return
        self._stop()
        n = self.logs.erase()
        self.statustext(f"Onboard logs erased ({n} files)", m.MAV_SEVERITY_NOTICE, sender)

    def _on_end(self, msg: Any, sender: Sender) -> None:
        if self._ours(msg):
            self._stop()

    def _stop(self) -> None:
        if self._send is not None:
            self._send[2].close()
            self._send = None

    def service(self) -> None:
        if self._send is None:
            return
        to, log_id, fh, ofs, end, size = self._send
        for _ in range(BURST):
            fh.seek(ofs)
            data = fh.read(min(CHUNK, end - ofs)) if ofs < end else b""
            self.ep.reply(to, m.MAVLink_log_data_message(log_id, ofs, len(data),
                                                         data.ljust(CHUNK, b"\0")))
            ofs += len(data)
            if len(data) < CHUNK or ofs >= end:
                if len(data) == CHUNK and ofs >= size:  # the file ends on a chunk boundary
                    self.ep.reply(to, m.MAVLink_log_data_message(log_id, ofs, 0, bytes(CHUNK)))
                self._stop()
                return
        self._send = (to, log_id, fh, ofs, end, size)
