"""A faulty CAN bus for testing: the SITL's transmit side loses, duplicates and reorders frames,
and injects frames of unknown type and broken multi-frame transfers (``uuv-sitl --can-faults``).

Spec: comma-separated ``NAME=VALUE`` with probabilities per frame ``loss``, ``dup``,
``reorder`` (the frame is held back and sent after the next one), ``junk`` (an extra frame:
half of them a message type nobody knows, half the start of a multi-frame transfer that never
ends), and ``seed``; e.g. ``loss=0.1,dup=0.02``. Seeded, so a failing run can be repeated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

KEYS = ("loss", "dup", "reorder", "junk", "seed")


class FaultSpecError(ValueError):
    pass


@dataclass(frozen=True)
class FaultSpec:
    loss: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    junk: float = 0.0
    seed: int = 1

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        values: dict[str, float] = {}
        for part in filter(None, (p.strip() for p in text.split(","))):
            key, sep, raw = part.partition("=")
            if not sep or key not in KEYS:
                raise FaultSpecError(f"--can-faults: {part!r} is not NAME=VALUE with NAME one "
                                     f"of {', '.join(KEYS)}")
            try:
                v = float(raw)
            except ValueError:
                raise FaultSpecError(f"--can-faults: {key} {raw!r} is not a number") from None
            if key != "seed" and not 0.0 <= v <= 1.0:
                raise FaultSpecError(f"--can-faults: {key} {v:g} is not a probability (0 ... 1)")
            values[key] = v
        seed = int(values.pop("seed", 1))
        return cls(seed=seed, **values)


class FaultyIO:
    """Wraps the frame I/O of a CanNode (``send``, ``recv``, ``close``)."""

    def __init__(self, io: Any, spec: FaultSpec) -> None:
        self.io = io
        self.spec = spec
        self.rng = np.random.default_rng(spec.seed)
        self._held: tuple[int, bytes, bool] | None = None
        self.counts = {"sent": 0, "lost": 0, "duplicated": 0, "reordered": 0, "junk": 0}

    def send(self, can_id: int, data: bytes, fd: bool) -> None:
        s, r = self.spec, self.rng
        if s.junk and r.random() < s.junk:
            self._junk(can_id, fd)
        if s.loss and r.random() < s.loss:
            self.counts["lost"] += 1
            return
        if s.reorder and self._held is None and r.random() < s.reorder:
            self._held = (can_id, data, fd)
            self.counts["reordered"] += 1
            return
        self._out(can_id, data, fd)
        if s.dup and r.random() < s.dup:
            self.counts["duplicated"] += 1
            self._out(can_id, data, fd)
        if self._held is not None:
            held, self._held = self._held, None
            self._out(*held)

    def _out(self, can_id: int, data: bytes, fd: bool) -> None:
        self.counts["sent"] += 1
        self.io.send(can_id, data, fd)

    def _junk(self, can_id: int, fd: bool) -> None:
        self.counts["junk"] += 1
        source = can_id & 0x7F
        if self.rng.random() < 0.5:  # a message type id no node knows (DroneCAN: 16 bits)
            unknown = (24 << 24) | (0xEEEE << 8) | source
            self.io.send(unknown, bytes([0xC0 | int(self.rng.integers(0, 32))]), fd)
        else:  # start of a transfer (start bit, no end bit) that never continues
            tid = int(self.rng.integers(0, 32))
            self.io.send(can_id, bytes(7) + bytes([0x80 | tid]), fd)

    def recv(self, timeout: float | None) -> Any:
        return self.io.recv(timeout)

    def close(self) -> None:
        self.io.close()
