"""Raw CAN frame I/O under the DroneCAN node: one small interface, two implementations.

``PythonCanIO`` works with any python-can bus. ``UdpMulticastIO`` is a fast path for the SITL's
default virtual bus, python-can's ``udp_multicast``: it reads and writes that bus's socket with
the same wire format (one msgpack map per frame, as ``can.interfaces.udp_multicast.utils``),
skipping the per-frame ``can.Message`` objects. Measured here: 14.6 -> 6.8 us per received
frame and 8.2 -> 6.8 us per sent frame; a lockstep step moves about 19 frames through each
process. Other python-can clients on the bus see no difference (tests check both directions).

Isolation of channels: python-can binds its socket to the wildcard address and the bus's
port, and on Linux such a socket receives every multicast group that any socket on the host
joined on that port (``IPV6_MULTICAST_ALL`` is on by default), so two stacks on
``ff01::7575:7701`` and ``ff01::7575:7702`` would hear each other. ``UdpMulticastIO`` turns
that option off on the bus's own socket (Linux >= 4.20), keeping python-can's socket, port
and wire format, so a stock python-can ``udp_multicast`` bus on the same channel still talks
to us. Where the kernel refuses the option, it checks each datagram's destination group
(``IPV6_PKTINFO``) instead, and drops and counts foreign ones (``foreign``).
"""

from __future__ import annotations

import select
import socket
import time
from collections import deque
from typing import Any, NamedTuple

import can
import msgpack


class Frame(NamedTuple):
    can_id: int
    data: bytes
    extended: bool
    fd: bool
    timestamp: float  # monotonic receive time, s


class PythonCanIO:
    """Frames through a python-can bus's public API."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.rejected = 0  # error and remote frames

    def send(self, can_id: int, data: bytes, fd: bool) -> None:
        self.bus.send(can.Message(arbitration_id=can_id, is_extended_id=True, data=data,
                                  is_fd=fd, check=False))

    def recv(self, timeout: float | None) -> Frame | None:
        while True:
            msg = self.bus.recv(timeout)
            if msg is None:
                return None
            if msg.is_error_frame or msg.is_remote_frame:
                self.rejected += 1
                timeout = 0.0
                continue
            return Frame(msg.arbitration_id, bytes(msg.data), msg.is_extended_id, msg.is_fd,
                         time.monotonic())

    def close(self) -> None:
        self.bus.shutdown()


# Linux socket options (not all are in Python's socket module)
IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)
IPV6_MULTICAST_ALL = getattr(socket, "IPV6_MULTICAST_ALL", 29)


def receive_only_joined_groups(sock: socket.socket) -> bool:
    """Turn off reception of groups this socket did not join; False where the kernel cannot."""
    try:
        if sock.family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, IPV6_MULTICAST_ALL, 0)
        else:
            sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
    except OSError:
        return False
    return True


class UdpMulticastIO:
    """Frames straight through a python-can ``udp_multicast`` bus's socket (same wire format)."""

    RCVBUF = 1 << 20  # bytes: absorb bursts (the kernel may cap it at net.core.rmem_max)
    ECHO_MEMORY = 4096  # datagrams remembered for echo suppression

    def __init__(self, bus: can.BusABC, check_destination: bool | None = None) -> None:
        """``check_destination``: check each datagram's group in user space (default: only
        where the kernel cannot filter; True forces it, for tests)."""
        mc = bus._multicast  # type: ignore[attr-defined]
        self.bus = bus
        self.sock: socket.socket = mc._socket
        self.dest = mc._send_destination
        self.sock.setblocking(False)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.RCVBUF)
        except OSError:
            pass
        isolated = receive_only_joined_groups(self.sock)
        self.check_destination = not isolated if check_destination is None \
            else check_destination
        self.foreign = 0  # datagrams of another group, dropped (destination check)
        self._group = socket.inet_pton(self.sock.family, self.dest[0])
        if self.check_destination:
            if self.sock.family == socket.AF_INET6:
                self.sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_RECVPKTINFO, 1)
                self._anc = socket.CMSG_SPACE(20) + socket.CMSG_SPACE(16)  # + timestamp
                self._dest_of = self._dest_v6
            else:
                self.sock.setsockopt(socket.IPPROTO_IP, getattr(socket, "IP_PKTINFO", 8), 1)
                self._anc = socket.CMSG_SPACE(12) + socket.CMSG_SPACE(16)
                self._dest_of = self._dest_v4
        # what another group's traffic queued between python-can's bind and the option above
        self.stale = self._drain()
        self.rejected = 0
        self._template: dict[str, Any] = {
            "timestamp": 0.0, "arbitration_id": 0, "is_extended_id": True,
            "is_remote_frame": False, "is_error_frame": False, "channel": None, "dlc": 0,
            "data": b"", "is_fd": False, "bitrate_switch": False, "error_state_indicator": False,
        }
        self._packer = msgpack.Packer(use_bin_type=True)
        self._fileno = self.sock.fileno()
        # Our own datagrams come back (multicast loopback); recognise them by their bytes
        # (unique: they carry the send time) and drop them before unpacking.
        self._sent: set[bytes] = set()
        self._sent_order: deque[bytes] = deque()
        self.echoes = 0

    @staticmethod
    def supports(bus: can.BusABC) -> bool:
        mc = getattr(bus, "_multicast", None)
        return (type(bus).__name__ == "UdpMulticastBus" and mc is not None
                and isinstance(getattr(mc, "_socket", None), socket.socket)
                and getattr(mc, "_send_destination", None) is not None)

    def send(self, can_id: int, data: bytes, fd: bool) -> None:
        d = self._template
        d["timestamp"] = time.time()
        d["arbitration_id"] = can_id
        d["dlc"] = len(data)
        d["data"] = data
        d["is_fd"] = fd
        packet = self._packer.pack(d)
        try:
            self.sock.sendto(packet, self.dest)
        except OSError as exc:
            raise can.CanOperationError(f"failed to send via socket: {exc}") from exc
        self._sent.add(packet)
        self._sent_order.append(packet)
        if len(self._sent_order) > self.ECHO_MEMORY:
            self._sent.discard(self._sent_order.popleft())

    def _drain(self) -> int:
        n = 0
        try:
            while True:
                self.sock.recv(4096)
                n += 1
        except OSError:
            return n

    @staticmethod
    def _dest_v6(anc: list[tuple[int, int, bytes]]) -> bytes | None:
        for level, kind, data in anc:
            if level == socket.IPPROTO_IPV6 and kind == socket.IPV6_PKTINFO:
                return data[:16]  # struct in6_pktinfo: the destination address first
        return None

    @staticmethod
    def _dest_v4(anc: list[tuple[int, int, bytes]]) -> bytes | None:
        for level, kind, data in anc:
            if level == socket.IPPROTO_IP and kind == getattr(socket, "IP_PKTINFO", 8):
                return data[8:12]  # struct in_pktinfo: ifindex, local address, destination
        return None

    def _recv_checked(self) -> bytes:
        """The next datagram of our group (the destination check, where the kernel cannot)."""
        while True:
            raw, anc, _, _ = self.sock.recvmsg(4096, self._anc)
            dest = self._dest_of(anc)
            if dest is None or dest == self._group:
                return raw
            self.foreign += 1

    def recv(self, timeout: float | None) -> Frame | None:
        while True:
            try:
                # the plain recv on the hot path; the checked one only where the kernel cannot
                raw = self._recv_checked() if self.check_destination else self.sock.recv(4096)
            except BlockingIOError:
                if timeout is not None and timeout <= 0:
                    return None
                ready, _, _ = select.select([self._fileno], [], [], timeout)
                if not ready:
                    return None
                timeout = 0.0
                continue
            except OSError as exc:
                raise can.CanOperationError(f"failed to receive via socket: {exc}") from exc
            if raw in self._sent:
                self._sent.discard(raw)
                self.echoes += 1
                continue
            try:
                d = msgpack.unpackb(raw, raw=False)
                if d.get("is_error_frame") or d.get("is_remote_frame"):
                    self.rejected += 1
                    continue
                return Frame(int(d["arbitration_id"]), bytes(d["data"]),
                             bool(d["is_extended_id"]), bool(d.get("is_fd", False)),
                             time.monotonic())
            except (ValueError, TypeError, KeyError, AttributeError, msgpack.UnpackException):
                self.rejected += 1  # not a python-can frame (not even a map): garbage
                continue

    def close(self) -> None:
        self.bus.shutdown()


def frame_io(bus: can.BusABC) -> PythonCanIO | UdpMulticastIO:
    return UdpMulticastIO(bus) if UdpMulticastIO.supports(bus) else PythonCanIO(bus)
