"""MAVLink framing of received bytes: whole datagrams one at a time, serial and TCP as a stream.

pymavlink's own parser is one buffer per connection that gives back one message per call and,
after a bad prefix, consumes one byte per call; behind a burst of garbage, valid frames waited
there for minutes, and on a UDP port one peer's garbage delayed every other peer. Here:

* A **datagram** is framed on its own: nothing is carried to the next datagram, so garbage or a
  truncated frame never delays or corrupts the frames of the next one, and one UDP peer's
  garbage never touches another's frames. Inside a datagram, every candidate frame start
  (0xFD MAVLink 2, 0xFE MAVLink 1) is tried, so a valid frame after garbage is still found.
* A **stream** (serial radio, TCP) keeps at most one incomplete frame (<= 280 bytes) for the
  next read. When that frame cannot be complete yet, a later candidate that is already a
  complete frame with a good CRC is taken at once (the resynchronisation a noisy radio needs:
  noise that looks like a long frame header never holds back the valid frame behind it).
* A candidate is accepted when its CRC, with the message's CRC_EXTRA, is right; garbage is
  skipped with C-level searches (``re``) and a C CRC (pymavlink's ``fastcrc`` path), so a
  datagram of garbage costs microseconds.

Counters per framer (per endpoint): bytes received, frames accepted, bytes dropped (not part of
any accepted frame), bad CRCs (complete frames of a known message with a wrong CRC), unknown
messages (complete frames of an id not in the dialect: they cannot be checked, and are skipped).
A frame inside the payload of another accepted frame is not looked for; a valid frame whose
bytes begin inside a longer, still incomplete frame on a stream is taken (only a deliberate
tunnel of MAVLink inside MAVLink could make that wrong).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from autopilot.links.mavlink.dialect import mavlink

STX_V2 = 0xFD
STX_V1 = 0xFE
IFLAG_SIGNED = 0x01
MAX_FRAME = 10 + 255 + 2 + 13  # MAVLink 2 header + payload + CRC + signature
_STX = re.compile(rb"[\xfd\xfe]")
_CRC_EXTRA = {msgid: cls.crc_extra for msgid, cls in mavlink.mavlink_map.items()}
_crc = mavlink.x25crc


@dataclass
class LinkCounters:
    bytes: int = 0
    frames: int = 0
    dropped_bytes: int = 0
    bad_crc: int = 0
    unknown: int = 0
    refused: int = 0  # framed and CRC-valid, refused by decoding (signing)

    @property
    def errors(self) -> int:
        """Frames rejected at the parser (SYS_STATUS ``errors_comm``)."""
        return self.bad_crc + self.unknown


_OK, _INCOMPLETE, _INVALID, _BAD_CRC, _UNKNOWN = range(5)


def _candidate(buf: bytes, i: int, n: int) -> tuple[int, int]:
    """(verdict, length) of the frame that would start at ``buf[i]``."""
    if buf[i] == STX_V2:
        if i + 10 > n:
            return _INCOMPLETE, 0
        flags = buf[i + 2]
        if flags & ~IFLAG_SIGNED:
            return _INVALID, 0
        plen = buf[i + 1]
        length = 12 + plen + (13 if flags & IFLAG_SIGNED else 0)
        msgid = buf[i + 7] | buf[i + 8] << 8 | buf[i + 9] << 16
        crc_at = i + 10 + plen
    else:
        if i + 6 > n:
            return _INCOMPLETE, 0
        plen = buf[i + 1]
        length = 8 + plen
        msgid = buf[i + 5]
        crc_at = i + 6 + plen
    if i + length > n:
        return _INCOMPLETE, length
    extra = _CRC_EXTRA.get(msgid)
    if extra is None:
        return _UNKNOWN, length
    crc = _crc(buf[i + 1:crc_at])
    crc.accumulate(bytes((extra,)))
    if crc.crc != (buf[crc_at] | buf[crc_at + 1] << 8):
        return _BAD_CRC, length
    return _OK, length


class Framer:
    """Splits received bytes into MAVLink frames (bytes, not yet decoded); see the module."""

    def __init__(self) -> None:
        self.counters = LinkCounters()
        self._tail = b""

    def datagram(self, data: bytes) -> list[bytes]:
        """The frames of one datagram; whatever is not a whole valid frame is dropped."""
        self.counters.bytes += len(data)
        frames, _ = self._scan(data, stream=False)
        return frames

    def stream(self, data: bytes) -> list[bytes]:
        """The frames completed by ``data``, read from a byte stream after what came before."""
        self.counters.bytes += len(data)
        buf = self._tail + data if self._tail else data
        frames, keep = self._scan(buf, stream=True)
        self._tail = buf[keep:]
        return frames

    def reset(self) -> None:
        """A new stream (a TCP client reconnected): forget the incomplete frame."""
        if self._tail:
            self.counters.dropped_bytes += len(self._tail)
        self._tail = b""

    def _scan(self, buf: bytes, stream: bool) -> tuple[list[bytes], int]:
        c = self.counters
        frames: list[bytes] = []
        n = len(buf)
        pos = 0
        while pos < n:
            m = _STX.search(buf, pos)
            if m is None:
                c.dropped_bytes += n - pos
                return frames, n
            i = m.start()
            c.dropped_bytes += i - pos
            verdict, length = _candidate(buf, i, n)
            if verdict == _OK:
                frames.append(buf[i:i + length])
                c.frames += 1
                pos = i + length
                continue
            if verdict == _INCOMPLETE and stream:
                j = self._next_complete(buf, i + 1, n)
                if j is None:
                    return frames, i  # keep it: the rest of the frame may still come
                c.dropped_bytes += j - i
                pos = j
                continue
            if verdict == _BAD_CRC:
                c.bad_crc += 1
            elif verdict == _UNKNOWN:
                c.unknown += 1
            c.dropped_bytes += 1  # the magic byte; the bytes after it are tried again
            pos = i + 1
        return frames, n

    @staticmethod
    def _next_complete(buf: bytes, pos: int, n: int) -> int | None:
        """Start of the first complete, valid frame at or after ``pos``, if there is one."""
        while True:
            m = _STX.search(buf, pos)
            if m is None:
                return None
            if _candidate(buf, m.start(), n)[0] == _OK:
                return m.start()
            pos = m.start() + 1
