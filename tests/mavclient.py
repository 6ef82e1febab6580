"""A small pymavlink ground station for the integration tests."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Gcs:
    """pymavlink client talking to the autopilot's ``udpin:127.0.0.1:PORT`` endpoint."""

    def __init__(self, port: int, sysid: int = 255) -> None:
        self.c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=sysid,
                                            source_component=190)
        self.mav = self.c.mav
        self.texts: list[str] = []
        self._chunks: dict[int, dict[int, str]] = {}

    def beat(self) -> None:
        self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, types: str | list[str], timeout: float = 5.0,
             cond: Any = None) -> Any:
        end = time.monotonic() + timeout
        types = [types] if isinstance(types, str) else types
        while time.monotonic() < end:
            self.beat()
            m = self.c.recv_match(blocking=True, timeout=0.2)
            if m is None:
                continue
            if m.get_type() == "STATUSTEXT":
                self._text(m)
            if m.get_type() in types and (cond is None or cond(m)):
                return m
        raise AssertionError(f"no {types} within {timeout} s")

    def drain(self) -> int:
        """Read what is queued, without waiting; returns the count. A client that sat idle
        while another did the talking (MAVProxy's start) has a full socket buffer (212 KB,
        measured full with datagrams dropped); a one-shot reply arriving then is lost."""
        n = 0
        while (m := self.c.recv_match(blocking=False)) is not None:
            if m.get_type() == "STATUSTEXT":
                self._text(m)
            n += 1
        return n

    def _text(self, m: Any) -> None:
        """Collect STATUSTEXT, joining MAVLink 2 chunks (same id, chunk_seq 0, 1, ...)."""
        if m.id == 0:
            self.texts.append(m.text)
            return
        parts = self._chunks.setdefault(m.id, {})
        parts[m.chunk_seq] = m.text
        if len(m.text) < 50:  # the last chunk is short (or empty)
            self.texts.append("".join(parts[k] for k in sorted(parts)))
            del self._chunks[m.id]

    def connect(self, timeout: float = 15.0) -> Any:
        return self.recv("HEARTBEAT", timeout, cond=lambda m: m.get_srcComponent() == 1)

    def command(self, cmd: int, *params: float, timeout: float = 5.0) -> Any:
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        return self.recv("COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)

    def wait_text(self, fragment: str, timeout: float = 5.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for t in self.texts:
                if fragment in t:
                    return t
            try:
                self.recv("STATUSTEXT", 0.3)
            except AssertionError:
                pass
        raise AssertionError(f"no STATUSTEXT with {fragment!r}; got {self.texts}")

    def heartbeat(self, cond: Any = None, timeout: float = 5.0) -> Any:
        return self.recv("HEARTBEAT", timeout,
                         cond=lambda m: m.get_srcComponent() == 1 and (cond is None or cond(m)))

    def close(self) -> None:
        self.c.close()


@contextmanager
def mavsdk_autopilot(port: int, timeout: float = 15.0) -> Iterator[Any]:
    """A MAVSDK ground station listening on udp 127.0.0.1:PORT; yields the autopilot found."""
    import mavsdk

    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
        mavsdk.ComponentType.GROUND_STATION))
    try:
        assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == \
            mavsdk.ConnectionResult.SUCCESS
        system = sdk.first_autopilot(timeout)
        assert system is not None
        yield system
    finally:
        sdk.destroy()
