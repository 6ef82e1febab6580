"""The udp_multicast frame I/O fast path: garbage on the group is counted, never raised."""

from __future__ import annotations

import socket
import time

import msgpack

from autopilot.links.can_bus import open_bus
from autopilot.links.can_frames import frame_io

GROUP = "ff01::7575:7697"  # interface-local, a group of its own (the stack tests use another)


def test_datagrams_that_are_not_frames_are_counted() -> None:
    # Anyone on the host can send to the group. Not msgpack at all, msgpack that is not a map
    # (an int, a list: the map lookups would fail with AttributeError), a map without the frame
    # keys, and a reserved msgpack byte: four rejections, no exception, and a real frame sent
    # after them still comes through.
    bus = open_bus("udp_multicast", GROUP)
    io = frame_io(bus)
    other = open_bus("udp_multicast", GROUP)
    sender = socket.socket(socket.AF_INET6, socket.SOCK_DGRAM)
    try:
        for junk in (b"\x01", msgpack.packb([1, 2]), msgpack.packb({"x": 1}), b"\xc1"):
            sender.sendto(junk, io.dest)  # type: ignore[attr-defined]
        frame_io(other).send(0x0C07D014, b"\x01\x02", False)
        deadline = time.monotonic() + 2.0
        got = None
        while got is None and time.monotonic() < deadline:
            got = io.recv(0.1)
        assert got is not None and (got.can_id, got.data) == (0x0C07D014, b"\x01\x02")
        assert io.rejected == 4  # type: ignore[union-attr]
    finally:
        sender.close()
        bus.shutdown()
        other.shutdown()
