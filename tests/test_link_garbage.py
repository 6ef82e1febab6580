"""A burst of garbage on a MAVLink link never makes the vehicle deaf (issue 14, part 1).

The burst is the one a hostile or broken ground station sends: one third each random bytes
(1-300 bytes, half of them starting with the MAVLink 2 magic 0xFD), valid frames with 1-3 bits
flipped, and valid frames cut short at a random length. After it ends, a valid command from any
peer must be answered within 0.2 s: the datagrams still queued when it ends are a few hundred
at most (the socket's receive buffer), and each is parsed on its own in microseconds.
"""

from __future__ import annotations

import re
import socket
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.fuzz_mavlink import Fuzzer
from tests.mavclient import Gcs, free_udp_port, mavutil

ml = mavutil.mavlink
BURST = 6000  # datagrams, as in the report (about 3 s at 2,000 a second)
ANSWER_S = 0.2  # the requirement: answered within 0.2 s of the end of the burst
KINDS = ("random bytes", "bit flips", "truncated")


def hostile(n: int, seed: int) -> list[bytes]:
    fz = Fuzzer(seed)
    return [fz.case(KINDS[i % 3]) for i in range(n)]


def drain(sock: socket.socket) -> int:
    n = 0
    try:
        while sock.recv(65535, socket.MSG_DONTWAIT):
            n += 1
    except BlockingIOError:
        pass
    return n


def send_burst(send: Callable[[bytes], None], data: list[bytes], rate: float | None,
               drain_socks: list[socket.socket]) -> float:
    """Send ``data`` at ``rate`` datagrams a second (None: as fast as possible); the telemetry
    and replies that arrive meanwhile are thrown away. Returns the end time (monotonic)."""
    t0 = time.monotonic()
    for i, d in enumerate(data):
        send(d)  # a blocking socket: every datagram is really sent
        if i % 50 == 49:
            for s in drain_socks:
                drain(s)
            if rate is not None:
                ahead = t0 + (i + 1) / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
    t_end = time.monotonic()
    for s in drain_socks:
        drain(s)
    return t_end


def wait_for(gcs: Gcs, mtype: str, cond: Callable[[Any], bool], timeout: float = 5.0
             ) -> float | None:
    """Monotonic time the first matching message arrived at ``gcs``, None if none did."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = gcs.c.recv_match(blocking=True, timeout=0.02)
        if m is not None and m.get_type() == mtype and cond(m):
            return time.monotonic()
    return None


def requests(gcs: Gcs) -> list[tuple[str, Callable[[], None], str, Callable[[Any], bool]]]:
    """Three commands a ground station sends and the answer each gets (name, send, answer)."""
    return [
        ("PARAM_REQUEST_READ", lambda: gcs.mav.param_request_read_send(1, 1, b"MIS_SPEED", -1),
         "PARAM_VALUE", lambda m: m.param_id == "MIS_SPEED"),
        ("MISSION_REQUEST_LIST", lambda: gcs.mav.mission_request_list_send(1, 1, 0),
         "MISSION_COUNT", lambda m: True),
        ("REQUEST_MESSAGE", lambda: gcs.mav.command_long_send(
            1, 1, ml.MAV_CMD_REQUEST_MESSAGE, 0, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            0, 0, 0, 0, 0, 0),
         "COMMAND_ACK", lambda m: m.command == ml.MAV_CMD_REQUEST_MESSAGE and m.result == 0),
    ]


def answer_times(gcs: Gcs, t_end: float) -> dict[str, tuple[float, int]]:
    """Each request in turn after the burst, re-sent every 50 ms until answered, as a ground
    station's command protocol retries; (seconds from the end of the burst, or from its own
    first sending, to the answer, inf if none within 5 s; times it was sent)."""
    out: dict[str, tuple[float, int]] = {}
    for name, send, answer, cond in requests(gcs):
        sends = 0
        t = None
        end = time.monotonic() + 5.0
        while t is None and time.monotonic() < end:
            send()
            sends += 1
            t = wait_for(gcs, answer, cond, timeout=0.05)
        out[name] = (float("inf") if t is None else t - t_end, sends)
        t_end = time.monotonic()  # the next one is measured from its own sending
    return out


def kernel_drops(port: int, remote: bool = False) -> int:
    """Datagrams the kernel dropped for the UDP socket bound to (or, ``remote``, connected to
    or sending to) 127.0.0.1:``port`` because its receive buffer was full (/proc/net/udp)."""
    total = 0
    for line in open("/proc/net/udp").read().splitlines()[1:]:
        f = line.split()
        addr = f[2] if remote else f[1]
        if addr == f"0100007F:{port:04X}":
            total += int(f[-1])
    return total


def describe(times: dict[str, tuple[float, int]]) -> str:
    return ", ".join(f"{k} answered {v * 1000:.0f} ms after ({n} sent)"
                     for k, (v, n) in times.items())


def parse_counts(line: str) -> dict[str, int]:
    """The numbers of the vehicle's stop summary line for one endpoint."""
    m = re.search(r"(\d+) frames, (\d+) of (\d+) bytes dropped, (\d+) bad CRC, (\d+) unknown",
                  line)
    assert m is not None, line
    return dict(zip(("frames", "dropped", "bytes", "bad CRC", "unknown"),
                    map(int, m.groups()), strict=True))


def gcs_socket(gcs: Gcs) -> tuple[socket.socket, Callable[[bytes], None]]:
    c = gcs.c
    if c.udp_server:  # udpin: to the vehicle, the one client heard from
        (vehicle,) = c.clients
        return c.port, lambda d: c.port.sendto(d, vehicle)
    return c.port, lambda d: c.port.sendto(d, c.destination_addr)


@pytest.mark.parametrize("source,size,rate", [
    ("own socket", BURST, 2000.0),
    ("second peer", BURST, 2000.0),
    ("own socket", 10 * BURST, 20000.0),  # 10x the size at 10x the rate: still kept up with
    ("own socket", 10 * BURST, None),  # as fast as the sender can: the kernel drops most
])
def test_vehicle_answers_at_once_after_a_garbage_burst(stack, figure, source, size,
                                                       rate) -> None:
    s, gcs = stack(speedup=1.0)
    gcs.mav.param_request_list_send(1, 1)
    assert wait_for(gcs, "PARAM_VALUE", lambda m: m.param_index == 0) is not None
    sock, send = gcs_socket(gcs)
    drains = [sock]
    peer = None
    if source == "second peer":
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = ("127.0.0.1", s.port)
        send = lambda d: peer.sendto(d, dest)  # noqa: E731
        drains.append(peer)
    data = hostile(size, seed=size + len(source))
    t0 = time.monotonic()
    sock.setblocking(True)
    t_end = send_burst(send, data, rate, drains)
    sock.setblocking(False)
    times = answer_times(gcs, t_end)
    drops = kernel_drops(s.port)
    if peer is not None:
        peer.close()
    assert s.ap is not None and s.ap.p.poll() is None, s.ap and s.ap.output
    s.ap.stop()
    # the stop summary's line for this endpoint (the last one naming it)
    counts = [ln for ln in s.ap.lines if f"MAVLink udpin:127.0.0.1:{s.port}: " in ln][-1]
    figure(f"garbage burst of {size} datagrams from the {source} in {t_end - t0:.1f} s, "
           f"{drops} dropped by the kernel (receive buffer full): {describe(times)}; "
           f"vehicle's count {counts.split(': ', 2)[2]}")
    assert max(t for t, _ in times.values()) <= ANSWER_S, times
    if rate == 2000.0:
        # paced as in the report (about 10 datagrams per pass of the autopilot's loop, the
        # socket holds some 200), the vehicle keeps up: the socket never overflows and every
        # command is answered at its first sending
        assert drops == 0 and all(n == 1 for _, n in times.values()), (drops, times)
    elif rate is not None:
        # at 10x that rate it keeps up on average, but a scheduling stall of the shared host
        # of about 10 ms fills the socket (seen once: 12 of 60,000 dropped); under 1 %
        assert drops < 0.01 * size, (drops, times)
    # the vehicle saw the garbage and counted it: every bit-flipped copy of a valid frame
    # (a third of the burst; a flip in the magic byte or the length makes it something else,
    # 2 of 12+ bytes) fails its CRC; nearly every byte received is dropped
    got = parse_counts(counts)
    assert got["frames"] < 200 and got["dropped"] > 0.9 * got["bytes"]
    if rate is not None:
        assert got["bad CRC"] >= 0.5 * (size - drops) / 3, got


def test_default_udpout_endpoint_answers_after_a_burst_from_the_gcs(stack, figure) -> None:
    """The report's set-up: the vehicle sends to a ground station listening on udpin (the
    default 14550 way), and the burst comes from that ground station's own socket."""
    port = free_udp_port()
    s, _ = stack(sitl=False)
    assert s.ap is not None
    s.ap.stop()
    s.start_autopilot("--mavlink", f"udpout:127.0.0.1:{port}")
    gcs = Gcs.__new__(Gcs)
    gcs.c = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                       source_component=190)
    gcs.mav = gcs.c.mav
    gcs.texts, gcs._chunks = [], {}
    try:
        gcs.connect()
        sock, send = gcs_socket(gcs)
        t0 = time.monotonic()
        sock.setblocking(True)
        t_end = send_burst(send, hostile(BURST, seed=7), 2000.0, [sock])
        sock.setblocking(False)
        times = answer_times(gcs, t_end)
        drops = kernel_drops(port, remote=True)
    finally:
        gcs.close()
    figure(f"garbage burst of {BURST} datagrams to the udpout endpoint in {t_end - t0:.1f} s, "
           f"{drops} dropped by the kernel: {describe(times)}")
    assert max(t for t, _ in times.values()) <= ANSWER_S, times
    assert drops == 0 and all(n == 1 for _, n in times.values()), (drops, times)
