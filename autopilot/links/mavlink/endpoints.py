"""MAVLink endpoints: several pymavlink connections at once, one encoder, a .tlog recorder.

URLs are pymavlink's (``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcpin:HOST:PORT``,
``tcp:HOST:PORT``, a serial device ``/dev/ttyUSB0,57600``). Every message is packed once
(MAVLink 2, one sequence) and written to every endpoint; on a ``udpin`` endpoint to every peer
heard from (that sent at least one valid frame), so several ground stations on one port all
get telemetry. A reply goes to the endpoint and peer the request came from.

Receiving does not use pymavlink's parser: pymavlink opens the sockets and devices, and
``framing.Framer`` frames what they deliver, each UDP datagram on its own and serial or TCP as
a stream, before pymavlink's ``decode`` (CRC, signing, fields) turns a frame into a message.
Each endpoint counts what its parser dropped; SYS_STATUS reports it per endpoint.
"""

from __future__ import annotations

import errno
import os
import struct
import time
from dataclasses import dataclass
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

from autopilot.links.mavlink.dialect import NAME as DIALECT  # noqa: E402
from autopilot.links.mavlink.dialect import mavlink  # noqa: E402
from autopilot.links.mavlink.framing import Framer, LinkCounters  # noqa: E402

DEFAULT_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")


class EndpointError(RuntimeError):
    pass


@dataclass
class Origin:
    """Where a received message came from: reply there."""

    endpoint: int
    peer: Any  # socket address for udpin, None otherwise


class _Capture:
    """File-like sink for pymavlink's encoder: keeps the last packed message."""

    def __init__(self) -> None:
        self.buf = b""

    def write(self, data: bytes) -> None:
        self.buf = bytes(data)


class TlogWriter:
    """``.tlog``: each message prefixed by its time, 8-byte big-endian microseconds."""

    def __init__(self, path: str) -> None:
        self._fh = open(path, "ab")  # noqa: SIM115

    def write(self, data: bytes) -> None:
        self._fh.write(struct.pack(">Q", int(time.time() * 1e6)) + data)

    def close(self) -> None:
        self._fh.close()


class _Link:
    """One endpoint's receive side: how bytes arrive, its framer, its counters."""

    def __init__(self, conn: Any, url: str) -> None:
        self.conn = conn
        self.url = url
        self.udp = isinstance(conn, mavutil.mavudp)
        self.framer = Framer()
        self._stream_port: Any = None
        self._rate_mark = (0, 0)  # (bytes, dropped bytes) at the last periodic SYS_STATUS
        self.errors_said = 0
        self.next_report = 0.0

    @property
    def counters(self) -> LinkCounters:
        return self.framer.counters

    def read(self) -> tuple[list[bytes], Any] | None:
        """The frames of one datagram (UDP) or of the bytes waiting (stream), with the peer;
        None when nothing is waiting."""
        c = self.conn
        if self.udp:
            try:
                data, addr = c.port.recvfrom(65535)
            except OSError as exc:  # nothing waiting, or an ICMP error of an earlier send
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                    return None
                raise
            frames = self.framer.datagram(data)
            if frames and c.udp_server:  # a peer that speaks MAVLink gets telemetry
                c.clients.add(addr)
                c.clients_last_alive[addr] = time.time()
            return frames, (addr if c.udp_server else None)
        data = c.recv(4096)
        if getattr(c, "port", None) is not self._stream_port:  # a new TCP client
            self._stream_port = getattr(c, "port", None)
            self.framer.reset()
        if not data:
            return None
        if isinstance(data, str):
            data = data.encode("latin-1")
        return self.framer.stream(bytes(data)), None

    def drop_rate(self) -> int:
        """Share of the bytes received since the last call that were dropped, in c%
        (SYS_STATUS ``drop_rate_comm``: 10000 = 100 %)."""
        c = self.counters
        b0, d0 = self._rate_mark
        self._rate_mark = (c.bytes, c.dropped_bytes)
        got = c.bytes - b0
        return min(10000, round(10000 * (c.dropped_bytes - d0) / got)) if got > 0 else 0

    def summary(self) -> str:
        c = self.counters
        return (f"{self.url}: {c.frames} frames, {c.dropped_bytes} of {c.bytes} bytes dropped, "
                f"{c.bad_crc} bad CRC, {c.unknown} unknown, {c.refused} refused")


class Endpoints:
    MAX_READS = 1000  # datagrams (or stream reads) per endpoint and call: bounds one call's work
    REPORT_PERIOD = 5.0  # s wall between two reports of one endpoint's parse errors

    def __init__(self, urls: list[str], sysid: int, compid: int = 1,
                 tlog: TlogWriter | None = None) -> None:
        self.urls = urls
        self.conns: list[Any] = []
        self.tlog = tlog
        for url in urls:
            try:
                c = mavutil.mavlink_connection(url, source_system=sysid,
                                               source_component=compid, autoreconnect=True,
                                               dialect=DIALECT)
            except Exception as exc:  # pymavlink raises bare exceptions for bad URLs
                self.close()
                raise EndpointError(f"cannot open MAVLink endpoint {url!r}: {exc}") from None
            self.conns.append(c)
        self.links = [_Link(c, u) for c, u in zip(self.conns, urls, strict=True)]
        self._cap = _Capture()
        self.mav = mavlink.MAVLink(self._cap, srcSystem=sysid, srcComponent=compid)

    def set_sysid(self, sysid: int) -> None:
        self.mav.srcSystem = sysid

    def fds(self) -> list[int]:
        out = []
        for c in self.conns:
            fd = getattr(c, "fd", None)
            if isinstance(fd, int) and fd >= 0:
                out.append(fd)
        return out

    def pack(self, msg: Any) -> bytes:
        self.mav.send(msg)
        return self._cap.buf

    def broadcast(self, msg: Any) -> None:
        """To every endpoint; pymavlink's udpin sends to every client it has heard.

        SYS_STATUS carries each endpoint's own receive errors (``errors_comm``,
        ``drop_rate_comm`` since the previous one), so it is packed once per endpoint."""
        if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            for link in self.links:
                self._stamp_link(msg, link, periodic=True)
                data = self.pack(msg)
                self._write(link.conn, data, None)
                if self.tlog is not None:
                    self.tlog.write(data)
            return
        data = self.pack(msg)
        for c in self.conns:
            self._write(c, data, None)
        if self.tlog is not None:
            self.tlog.write(data)

    def reply(self, origin: Origin, msg: Any) -> None:
        if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            self._stamp_link(msg, self.links[origin.endpoint], periodic=False)
        data = self.pack(msg)
        self._write(self.conns[origin.endpoint], data, origin.peer)
        if self.tlog is not None:
            self.tlog.write(data)

    @staticmethod
    def _stamp_link(msg: Any, link: _Link, periodic: bool) -> None:
        msg.errors_comm = min(0xFFFF, link.counters.errors)
        if periodic:
            msg.drop_rate_comm = link.drop_rate()

    def _write(self, conn: Any, data: bytes, peer: Any) -> None:
        try:
            if peer is not None:
                conn.port.sendto(data, peer)
            else:
                conn.write(data)
        except OSError:
            pass  # a GCS that went away (ECONNREFUSED on udpout): not our problem

    def receive(self, limit: int = 200) -> list[tuple[Any, Origin]]:
        """Messages waiting on all endpoints, with where they came from.

        Each datagram is framed on its own (``framing``); reading stops at ``limit`` messages
        or ``MAX_READS`` datagrams per endpoint, and what is not read yet waits in the socket
        with its datagram boundaries, so nothing is carried over between calls."""
        out: list[tuple[Any, Origin]] = []
        for i, link in enumerate(self.links):
            for _ in range(self.MAX_READS):
                if len(out) >= limit:
                    break
                try:
                    got = link.read()
                except OSError:
                    break  # a serial device that went away: the link layer keeps running
                if got is None:
                    break
                frames, peer = got
                for frame in frames:
                    msg = self._decode(link, frame)
                    if msg is None:
                        continue
                    if self.tlog is not None and msg.get_type() != "SETUP_SIGNING":  # a secret
                        self.tlog.write(frame)
                    out.append((msg, Origin(i, peer)))
        return out

    @staticmethod
    def _decode(link: _Link, frame: bytes) -> Any:
        """The message of a framed, CRC-checked frame; None when signing refuses it."""
        try:
            return link.conn.mav.decode(bytearray(frame))
        except Exception:  # MAVError: a bad signature (counted by signing) or a bad payload
            link.counters.refused += 1
            return None

    def error_reports(self, wall: float) -> list[str]:
        """Endpoints whose parser dropped frames since their last report, at most one line
        per endpoint every ``REPORT_PERIOD`` s (a burst of garbage is one line, not a flood)."""
        out = []
        for link in self.links:
            c = link.counters
            if c.errors > link.errors_said and wall >= link.next_report:
                out.append(f"MAVLink {link.url}: {c.errors - link.errors_said} corrupt frames "
                           f"ignored ({link.summary().split(': ', 1)[1]})")
                link.errors_said = c.errors
                link.next_report = wall + self.REPORT_PERIOD
        return out

    def summaries(self) -> list[str]:
        """One line per endpoint: what was received and what was dropped."""
        return [link.summary() for link in self.links]

    def close(self) -> None:
        for c in self.conns:
            try:
                c.close()
            except Exception:
                pass
        if self.tlog is not None:
            self.tlog.close()
