"""A seeded generator of hostile MAVLink datagrams for the reliability suite.

Kinds: random bytes; valid frames cut short; valid frames with bits flipped; frames with
unknown message ids; every message the vehicle handles with out-of-range, NaN and infinite
fields (never a value that is a legitimate command: the vehicle must refuse all of them);
state-changing messages that are valid but addressed to another system (must be ignored);
parameter names of 0, 16 and 17 characters; absurd mission counts.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from typing import Any

import numpy as np

from autopilot.links.mavlink.endpoints import mavlink as m

HANDLED = ("HEARTBEAT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET", "COMMAND_LONG",
           "COMMAND_INT", "SET_MODE", "REQUEST_DATA_STREAM", "TIMESYNC",
           "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
           "SET_ATTITUDE_TARGET", "MANUAL_CONTROL", "SET_GPS_GLOBAL_ORIGIN", "MISSION_COUNT",
           "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
           "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
           "RC_CHANNELS_OVERRIDE")
BAD_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e20, -1e20)
COMMANDS = (400, 176, 20, 192, 300, 224, 512, 520, 511, 410, 245, 246, 31000, 0, 65535)
INT_RANGES = {"uint8_t": (0, 255), "int8_t": (-128, 127), "uint16_t": (0, 65535),
              "int16_t": (-32768, 32767), "uint32_t": (0, 2**32 - 1),
              "int32_t": (-2**31, 2**31 - 1), "uint64_t": (0, 2**64 - 1),
              "int64_t": (-2**63, 2**63 - 1)}
CLASSES = {m.mavlink_map[i].msgname: m.mavlink_map[i] for i in m.mavlink_map}
KINDS = ("random bytes", "truncated", "bit flips", "unknown id", "bad fields", "wrong target",
         "param names", "mission counts")


class Fuzzer:
    def __init__(self, seed: int, target: int = 1) -> None:
        self.rng = np.random.default_rng(seed)
        self.target = target
        self.enc = m.MAVLink(None, srcSystem=200, srcComponent=190)
        self.enc.robust_parsing = True

    def _bytes(self, lo: int, hi: int, n: int) -> bytes:
        return self.rng.integers(lo, hi, size=n, dtype=np.uint8).tobytes() if hi < 256 else \
            self.rng.integers(0, 256, size=n, dtype=np.uint16).astype(np.uint8).tobytes()

    def _pack(self, msg: Any) -> bytes:
        return bytes(msg.pack(self.enc))

    def _int(self, ftype: str, upper_only: bool = True) -> int:
        lo, hi = INT_RANGES[ftype]
        r = self.rng.random()
        if r < 0.4:
            return hi
        if r < 0.5 and not upper_only:
            return lo
        mid = (lo + hi) // 2
        return mid + int(self.rng.random() * (hi - mid))  # (uint64 exceeds numpy's int64)

    def _fields(self, cls: Any, target_ok: bool) -> list[Any]:
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        out: list[Any] = []
        for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            n = lengths.get(name, 0)
            if name in ("target_system", "target"):
                v: Any = self.target if target_ok else int(self.rng.integers(2, 255))
            elif name == "target_component":
                v = 1
            elif ftype == "char":
                v = self._bytes(33, 127, int(self.rng.integers(0, n + 1)))
            elif ftype in ("float", "double"):
                v = [self.rng.choice(BAD_FLOATS) for _ in range(n)] if n else \
                    float(self.rng.choice(BAD_FLOATS))
            elif name == "command":
                v = int(self.rng.choice(COMMANDS))
            elif name == "mission_type":
                v = int(self.rng.choice([0, 1, 2, 255, 7]))
            else:
                v = [self._int(ftype) for _ in range(n)] if n else self._int(ftype)
            out.append(v)
        return out

    def _bad_fields(self) -> bytes:
        name = str(self.rng.choice(HANDLED))
        cls = CLASSES[name]
        fields = self._fields(cls, target_ok=name not in ("MISSION_CLEAR_ALL",))
        if name == "MISSION_COUNT":
            fields[cls.fieldnames.index("count")] = int(self.rng.integers(2001, 65536))
        return self._pack(cls(*fields))

    def _wrong_target(self) -> bytes:
        """Valid, state-changing requests, addressed to another system: must be ignored."""
        t = int(self.rng.integers(2, 255))
        choice = int(self.rng.integers(0, 5))
        if choice == 0:
            msg = m.MAVLink_command_long_message(t, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)  # disarm
        elif choice == 1:
            msg = m.MAVLink_mission_clear_all_message(t, 1, 0)
        elif choice == 2:
            msg = m.MAVLink_param_set_message(t, 1, b"MIS_SPEED", 1.5, 9)
        elif choice == 3:
            msg = m.MAVLink_command_long_message(t, 1, 245, 0, 2, 0, 0, 0, 0, 0, 0)  # reset
        else:
            msg = m.MAVLink_set_mode_message(t, 1, 19)  # MANUAL
        return self._pack(msg)

    def _param_name(self) -> bytes:
        n = int(self.rng.choice([0, 16, 17]))
        name = self._bytes(65, 91, n)
        return self._pack(m.MAVLink_param_set_message(self.target, 1, name[:16],
                                                      float(self.rng.choice(BAD_FLOATS)), 9))

    def _valid(self) -> bytes:
        return self._pack(m.MAVLink_param_request_read_message(self.target, 1, b"MIS_SPEED", -1))

    def case(self, kind: str) -> bytes:
        rng = self.rng
        if kind == "random bytes":
            data = self._bytes(0, 256, int(rng.integers(1, 300)))
            return (b"\xfd" + data) if rng.random() < 0.5 else data
        if kind == "truncated":
            frame = self._bad_fields() if rng.random() < 0.5 else self._valid()
            return frame[:int(rng.integers(1, len(frame)))]
        if kind == "bit flips":
            frame = bytearray(self._valid() if rng.random() < 0.5 else self._bad_fields())
            for _ in range(int(rng.integers(1, 4))):
                i = int(rng.integers(0, len(frame)))
                frame[i] ^= 1 << int(rng.integers(0, 8))
            return bytes(frame)
        if kind == "unknown id":
            msgid = int(rng.integers(20000, 2**24))
            while msgid in m.mavlink_map:
                msgid = int(rng.integers(20000, 2**24))
            payload = self._bytes(0, 256, int(rng.integers(0, 64)))
            header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 200, 190,
                                 msgid & 0xFFFF, msgid >> 16)
            return header + payload + self._bytes(0, 256, 2)
        if kind == "bad fields":
            return self._bad_fields()
        if kind == "wrong target":
            return self._wrong_target()
        if kind == "param names":
            return self._param_name()
        cls = CLASSES["MISSION_COUNT"]
        return self._pack(cls(self.target, 1, int(rng.integers(2001, 65536)), 0))

    def cases(self, n: int) -> Iterator[tuple[str, bytes]]:
        for _ in range(n):
            kind = str(self.rng.choice(KINDS))
            yield kind, self.case(kind)
