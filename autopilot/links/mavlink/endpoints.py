"""MAVLink endpoints: several pymavlink connections at once, one encoder, a .tlog recorder.

URLs are pymavlink's (``udpout:HOST:PORT``, ``udpin:HOST:PORT``, ``tcpin:HOST:PORT``,
``tcp:HOST:PORT``, a serial device ``/dev/ttyUSB0,57600``). Every message is packed once
(MAVLink 2, one sequence) and written to every endpoint; on a ``udpin`` endpoint to every peer
heard from, so several ground stations on one port all get telemetry. A reply goes to the
endpoint and peer the request came from.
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
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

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


def _track_sender(conn: Any) -> None:
    """Make a pymavlink udpin connection remember who sent the last datagram (for replies)."""

    def recv(n: int | None = None) -> bytes:
        try:
            data, addr = conn.port.recvfrom(65535)
        except BlockingIOError:
            return b""
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                return b""
            raise
        conn.clients.add(addr)
        conn.clients_last_alive[addr] = time.time()
        conn.uuv_last_sender = addr
        return bytes(data)

    conn.uuv_last_sender = None
    conn.recv = recv


class Endpoints:
    def __init__(self, urls: list[str], sysid: int, compid: int = 1,
                 tlog: TlogWriter | None = None) -> None:
        self.urls = urls
        self.conns: list[Any] = []
        for url in urls:
            try:
                c = mavutil.mavlink_connection(url, source_system=sysid,
                                               source_component=compid, autoreconnect=True,
                                               dialect="ardupilotmega")
            except Exception as exc:  # pymavlink raises bare exceptions for bad URLs
                self.close()
                raise EndpointError(f"cannot open MAVLink endpoint {url!r}: {exc}") from None
            if getattr(c, "udp_server", False):
                _track_sender(c)
            self.conns.append(c)
        self._cap = _Capture()
        self.mav = mavlink.MAVLink(self._cap, srcSystem=sysid, srcComponent=compid)
        self.tlog = tlog
        self.rx_errors = 0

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
        """To every endpoint; pymavlink's udpin sends to every client it has heard."""
        data = self.pack(msg)
        for c in self.conns:
            self._write(c, data, None)
        if self.tlog is not None:
            self.tlog.write(data)

    def reply(self, origin: Origin, msg: Any) -> None:
        data = self.pack(msg)
        self._write(self.conns[origin.endpoint], data, origin.peer)
        if self.tlog is not None:
            self.tlog.write(data)

    def _write(self, conn: Any, data: bytes, peer: Any) -> None:
        try:
            if peer is not None:
                conn.port.sendto(data, peer)
            else:
                conn.write(data)
        except OSError:
            pass  # a GCS that went away (ECONNREFUSED on udpout): not our problem

    def receive(self, limit: int = 200) -> list[tuple[Any, Origin]]:
        """Messages waiting on all endpoints (at most ``limit``), with where they came from."""
        out: list[tuple[Any, Origin]] = []
        for i, c in enumerate(self.conns):
            while len(out) < limit:
                try:
                    msg = c.recv_msg()
                except Exception:  # a parser exception on garbage must not stop the vehicle
                    self.rx_errors += 1
                    continue
                if msg is None:
                    break
                if msg.get_type() == "BAD_DATA":
                    self.rx_errors += 1
                    continue
                peer = getattr(c, "uuv_last_sender", None)
                if self.tlog is not None and msg.get_type() != "SETUP_SIGNING":  # a secret
                    self.tlog.write(msg.get_msgbuf())
                out.append((msg, Origin(i, peer)))
        return out

    def close(self) -> None:
        for c in self.conns:
            try:
                c.close()
            except Exception:
                pass
        if self.tlog is not None:
            self.tlog.close()
