"""MAVLink framing of received bytes (autopilot/links/mavlink/framing.py) and the endpoints on
it: a datagram is framed on its own, one UDP peer's garbage never touches another peer's
frames, a serial stream resynchronises on the next valid frame, and the counters add up."""

from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import mavlink as m
from autopilot.links.mavlink.framing import Framer
from tests.mavclient import free_udp_port

ENC = m.MAVLink(None, srcSystem=255, srcComponent=190)


def frame(i: int = 0) -> bytes:
    """A valid MAVLink 2 frame; ``i`` varies its type and contents."""
    kind = i % 3
    if kind == 0:
        msg = m.MAVLink_param_request_read_message(1, 1, b"MIS_SPEED", i)
    elif kind == 1:
        msg = m.MAVLink_heartbeat_message(6, 8, 0, i & 0xFFFF, 0, 3)
    else:
        msg = m.MAVLink_command_long_message(1, 1, 512, 0, 33, i, 0, 0, 0, 0, 0)
    return bytes(msg.pack(ENC))


valid_frames = st.integers(0, 10_000).map(frame)
garbage = st.binary(min_size=0, max_size=300)


# -- one datagram -----------------------------------------------------------------------------
def test_counts_of_a_clean_a_corrupted_an_unknown_and_a_truncated_frame() -> None:
    f = Framer()
    good = frame(0)
    bad = bytearray(frame(1))
    bad[12] ^= 0x10  # a payload bit: the CRC no longer matches
    # MAVLink 2 header of message id 0x7FFFFF (not in the dialect), 4 payload bytes, CRC
    unknown = bytes([0xFD, 4, 0, 0, 0, 1, 1, 0xFF, 0xFF, 0x7F, 1, 2, 3, 4, 0, 0])
    truncated = frame(2)[:9]
    assert f.datagram(good) == [good]
    assert f.datagram(bytes(bad)) == []
    assert f.datagram(unknown) == []
    assert f.datagram(truncated) == []
    c = f.counters
    assert (c.frames, c.bad_crc, c.unknown) == (1, 1, 1)
    # every byte but the good frame's is dropped
    assert c.bytes == len(good) + len(bad) + len(unknown) + len(truncated)
    assert c.dropped_bytes == c.bytes - len(good)
    assert c.errors == 2  # SYS_STATUS errors_comm: the bad CRC and the unknown message


@settings(derandomize=True, max_examples=300)
@given(st.lists(st.tuples(garbage, valid_frames), min_size=1, max_size=6), garbage)
def test_every_valid_frame_of_a_datagram_is_found_among_garbage(parts, tail) -> None:
    """Garbage (with magic bytes and fake headers) before, between and after valid frames in
    one datagram: every valid frame comes out, in order, and every other byte is dropped."""
    data = b"".join(g + fr for g, fr in parts) + tail
    f = Framer()
    out = f.datagram(data)
    want = [fr for _, fr in parts]
    # garbage may, by chance, itself hold a whole valid frame (a CRC match): allow extra
    # frames, but every wanted frame must come out in order
    it = iter(out)
    assert all(any(got == w for got in it) for w in want), (out, want)
    assert f.counters.dropped_bytes == len(data) - sum(map(len, out))


@settings(derandomize=True, max_examples=200)
@given(garbage, valid_frames)
def test_a_datagram_never_delays_or_corrupts_the_next(first, fr) -> None:
    """Whatever the first datagram held (garbage, or a frame header promising more bytes),
    the valid frame of the next datagram comes out of that datagram, unchanged."""
    f = Framer()
    f.datagram(first + fr[:7])  # ends in the start of a frame that never completes
    assert f.datagram(fr) == [fr]


# -- a stream (serial radio, TCP) -------------------------------------------------------------
@settings(derandomize=True, max_examples=200)
@given(st.lists(st.tuples(garbage, valid_frames), min_size=1, max_size=6),
       st.lists(st.integers(1, 40), min_size=1, max_size=50))
def test_a_stream_resynchronises_on_each_valid_frame_as_soon_as_it_is_complete(parts,
                                                                              cuts) -> None:
    """Noise between frames, bytes arriving in arbitrary pieces: each valid frame comes out
    in the read that completes it, not later (noise that looks like the header of a long
    frame does not hold it back)."""
    data = b"".join(g + fr for g, fr in parts)
    ends, pos = [], 0
    for g, fr in parts:
        pos += len(g) + len(fr)
        ends.append(pos)  # where each wanted frame's last byte is
    f = Framer()
    got: list[bytes] = []
    fed = 0
    k = 0
    while fed < len(data):
        step = cuts[k % len(cuts)]
        k += 1
        got += f.stream(data[fed:fed + step])
        fed = min(len(data), fed + step)
        complete = [fr for (_, fr), e in zip(parts, ends, strict=True) if e <= fed]
        it = iter(got)
        assert all(any(g == w for g in it) for w in complete), (fed, got, complete)
    assert len(f._tail) <= 280  # at most one incomplete frame is kept


def test_a_stream_keeps_an_incomplete_frame_for_the_next_read() -> None:
    f = Framer()
    fr = frame(5)
    assert f.stream(b"\x00\x11" + fr[:10]) == []
    assert f.stream(fr[10:]) == [fr]
    assert f.counters.dropped_bytes == 2


# -- endpoints on real sockets ---------------------------------------------------------------
@pytest.fixture
def udpin() -> tuple[Endpoints, int]:
    port = free_udp_port()
    ep = Endpoints([f"udpin:127.0.0.1:{port}"], sysid=1)
    yield ep, port
    ep.close()


def receive_all(ep: Endpoints, want: int, timeout: float = 2.0) -> list:
    out: list = []
    end = time.monotonic() + timeout
    while len(out) < want and time.monotonic() < end:
        out += ep.receive()
        time.sleep(0.001)
    return out


def test_one_peers_garbage_never_touches_another_peers_frames(udpin) -> None:
    ep, port = udpin
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind(("127.0.0.1", 0))
    try:
        rng = np.random.default_rng(3)
        for i in range(50):
            # A: a frame cut short, then noise; B: a valid frame, sent right after A's
            a.sendto(frame(i)[:int(rng.integers(1, 20))], ("127.0.0.1", port))
            a.sendto(b"\xfd\xff" + rng.bytes(int(rng.integers(0, 30))), ("127.0.0.1", port))
            b.sendto(frame(i), ("127.0.0.1", port))
        got = receive_all(ep, 50)
        assert [bytes(msg.get_msgbuf()) for msg, _ in got] == [frame(i) for i in range(50)]
        assert {o.peer for _, o in got} == {b.getsockname()}
        # the peer that only sent garbage is not a telemetry client
        assert ep.conns[0].clients == {b.getsockname()}
    finally:
        a.close()
        b.close()


def test_sys_status_carries_the_endpoints_own_receive_errors(udpin) -> None:
    """errors_comm counts the frames refused at the parser on this endpoint; drop_rate_comm
    is the share of bytes dropped since the previous SYS_STATUS, in c%."""
    ep, port = udpin
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        good = frame(0)
        bad = bytearray(frame(3))
        bad[-3] ^= 1
        gcs.sendto(good, ("127.0.0.1", port))
        for _ in range(3):
            gcs.sendto(bytes(bad), ("127.0.0.1", port))
        assert len(receive_all(ep, 1)) == 1
        time.sleep(0.05)
        ep.receive()
        ep.broadcast(m.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0))
        gcs.settimeout(2)
        msg = m.MAVLink(None).decode(bytearray(gcs.recv(300)))
        assert msg.errors_comm == 3
        # 3 corrupted frames of len(bad) bytes dropped out of len(good) + 3 len(bad) received
        assert msg.drop_rate_comm == round(10000 * 3 * len(bad) / (len(good) + 3 * len(bad)))
        ep.broadcast(m.MAVLink_sys_status_message(0, 0, 0, 0, 0, -1, -1, 0, 0, 0, 0, 0, 0))
        msg = m.MAVLink(None).decode(bytearray(gcs.recv(300)))
        assert (msg.errors_comm, msg.drop_rate_comm) == (3, 0)  # nothing received since
    finally:
        gcs.close()


def test_serial_link_resynchronises_through_noise_at_57600_baud() -> None:
    """A telemetry radio through a pseudo-terminal: valid frames with noise between them,
    written at 57600 baud pacing (5,760 bytes a second, in pieces of 1-32 bytes). Every frame
    is decoded, in order, soon after its last byte."""
    master, slave = os.openpty()
    ep = Endpoints([f"{os.ttyname(slave)},57600"], sysid=1)
    try:
        rng = np.random.default_rng(11)
        frames = [frame(i) for i in range(40)]
        stream = bytearray()
        ends = []
        for fr in frames:
            noise = rng.bytes(int(rng.integers(0, 40)))
            if rng.random() < 0.5:  # noise that looks like the start of a long frame
                noise = b"\xfd\xf0\x00" + noise
            stream += noise + fr
            ends.append(len(stream))
        got: list[tuple[float, bytes]] = []
        t0 = time.monotonic()
        sent_at: dict[int, float] = {}
        pos = 0
        while pos < len(stream):
            n = int(rng.integers(1, 33))
            os.write(master, bytes(stream[pos:pos + n]))
            pos += n
            now = time.monotonic()
            for i, e in enumerate(ends):
                if e <= pos and i not in sent_at:
                    sent_at[i] = now
            time.sleep(max(0.0, t0 + pos / 5760 - time.monotonic()))
            got += [(time.monotonic(), bytes(msg.get_msgbuf())) for msg, _ in ep.receive()]
        end = time.monotonic() + 1.0
        while len(got) < len(frames) and time.monotonic() < end:
            got += [(time.monotonic(), bytes(msg.get_msgbuf())) for msg, _ in ep.receive()]
            time.sleep(0.002)
        assert [b for _, b in got] == frames
        delays = [t - sent_at[i] for i, (t, _) in enumerate(got)]
        # decoded in the read loop pass after its last byte was written: one pacing sleep
        # (at most 32 bytes at 5,760 bytes/s = 5.6 ms) plus scheduling
        assert max(delays) < 0.05, delays
        assert ep.links[0].counters.dropped_bytes == len(stream) - sum(map(len, frames))
    finally:
        ep.close()
        os.close(master)
        os.close(slave)


def test_the_autopilot_answers_through_a_noisy_serial_radio(stack) -> None:
    """The real autopilot on a pseudo-terminal as its telemetry radio (``--mavlink
    /dev/pts/N,57600``): PARAM_REQUEST_READs with noise between them, written at 57600 baud
    pacing in pieces; every one is answered with its PARAM_VALUE through the same line."""
    s, _ = stack(sitl=False)
    assert s.ap is not None
    s.ap.stop()
    master, slave = os.openpty()
    try:
        os.set_blocking(master, False)
        s.start_autopilot("--mavlink", f"{os.ttyname(slave)},57600")
        enc = m.MAVLink(None, srcSystem=255, srcComponent=190)
        names = [b"MIS_SPEED", b"SYSID_THISMAV", b"REF_VMAX", b"MAN_GAIN", b"SURF_SPEED"]
        rng = np.random.default_rng(5)
        line = bytearray()
        for name in names * 2:
            noise = rng.bytes(int(rng.integers(5, 60)))
            if rng.random() < 0.5:
                noise = b"\xfd\xf0\x00" + noise  # looks like the start of a long frame
            line += noise + bytes(m.MAVLink_param_request_read_message(1, 1, name, -1)
                                  .pack(enc))
        parser = m.MAVLink(None)
        parser.robust_parsing = True
        answered: list[str] = []
        t0 = time.monotonic()
        pos = 0
        end = t0 + 15.0
        while time.monotonic() < end and len(answered) < len(names) * 2:
            if pos < len(line):
                n = int(rng.integers(1, 33))
                os.write(master, bytes(line[pos:pos + n]))
                pos += n
                time.sleep(max(0.0, t0 + pos / 5760 - time.monotonic()))
            else:
                time.sleep(0.01)
            try:
                data = os.read(master, 4096)
            except BlockingIOError:
                continue
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "PARAM_VALUE":
                    answered.append(msg.param_id)
        assert sorted(answered) == sorted(n.decode() for n in names * 2), answered
    finally:
        os.close(master)
        os.close(slave)
