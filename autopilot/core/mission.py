"""Mission items: what the vehicle accepts, how each is checked, where each one points.

An item is stored exactly as MISSION_ITEM_INT carries it (``x``/``y`` integers: degE7 in the
global frames, metres x 1e4 in LOCAL_NED; ``z`` float), so a download returns every field as it
was uploaded. Numbers are the MAVLink ``common.xml`` values; this module does not import
pymavlink (core layer: README's Layout).

Checks happen at upload, never at run time: an item the vehicle cannot execute is refused with
its sequence number and the MAV_MISSION_RESULT that names the field.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from autopilot.core.geodesy import Origin, ned_from_geodetic

# MAV_CMD
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_DELAY = 93
CONDITION_DELAY = 112
CONDITION_YAW = 115
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_SET_HOME = 179
# MAV_CMD_USER_1 ("user defined; the ground station does not show the vehicle flying through
# this item"): param1 1 allows the tilt authority from this item on, 0 keeps the vehicle level
# (docs/missions.md, "Tilt per leg")
TILT_PERMIT = 31010

COMMAND_NAMES = {
    NAV_WAYPOINT: "NAV_WAYPOINT", NAV_LOITER_UNLIM: "NAV_LOITER_UNLIM",
    NAV_LOITER_TURNS: "NAV_LOITER_TURNS", NAV_LOITER_TIME: "NAV_LOITER_TIME",
    NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH", NAV_LAND: "NAV_LAND", NAV_DELAY: "NAV_DELAY",
    CONDITION_DELAY: "CONDITION_DELAY", CONDITION_YAW: "CONDITION_YAW", DO_JUMP: "DO_JUMP",
    DO_CHANGE_SPEED: "DO_CHANGE_SPEED", DO_SET_HOME: "DO_SET_HOME",
    TILT_PERMIT: "USER_1 (tilt permit)",
}
# items with a position the vehicle goes to (x, y, z used)
POSITIONAL = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME})

# MAV_FRAME
FRAME_GLOBAL = 0
FRAME_LOCAL_NED = 1
FRAME_MISSION = 2
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6
GLOBAL_FRAMES = frozenset({FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_INT,
                           FRAME_GLOBAL_RELATIVE_ALT_INT})
RELATIVE_FRAMES = frozenset({FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT})
FRAMES = GLOBAL_FRAMES | {FRAME_LOCAL_NED, FRAME_MISSION}
FRAME_NAMES = {FRAME_GLOBAL: "GLOBAL", FRAME_LOCAL_NED: "LOCAL_NED", FRAME_MISSION: "MISSION",
               FRAME_GLOBAL_RELATIVE_ALT: "GLOBAL_RELATIVE_ALT", FRAME_GLOBAL_INT: "GLOBAL_INT",
               FRAME_GLOBAL_RELATIVE_ALT_INT: "GLOBAL_RELATIVE_ALT_INT"}

# MAV_MISSION_RESULT
ACCEPTED = 0
ERROR = 1
UNSUPPORTED_FRAME = 2
UNSUPPORTED = 3
NO_SPACE = 4
INVALID = 5
INVALID_PARAM = (6, 7, 8, 9, 10, 11, 12)  # param1 ... param4, x, y, z
INVALID_SEQUENCE = 13
DENIED = 14
OPERATION_CANCELLED = 15

LOCAL_SCALE = 1e4  # MISSION_ITEM_INT x, y in LOCAL_NED: metres x 1e4
MAX_ITEMS = 2000


@dataclass(frozen=True)
class MissionItem:
    """One item, fields as in MISSION_ITEM_INT (without target ids and mission_type)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"command {self.command}")

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, float | int]) -> MissionItem:
        values = {k: (int(d[k]) if k in _INT_FIELDS else float(d[k])) for k in _FIELDS}
        return cls(**values)  # type: ignore[arg-type]


_FIELDS = tuple(MissionItem.__dataclass_fields__)
_INT_FIELDS = frozenset({"seq", "frame", "command", "current", "autocontinue", "x", "y"})


class MissionError(ValueError):
    """An item the vehicle refuses; ``result`` is the MAV_MISSION_RESULT to answer with."""

    def __init__(self, seq: int, result: int, why: str) -> None:
        super().__init__(f"item {seq}: {why}")
        self.seq = seq
        self.result = result


def _set(v: float) -> bool:
    return not math.isnan(v)


def check_item(item: MissionItem) -> None:
    """Raise MissionError if this item cannot be executed (fields checked one by one)."""
    seq, cmd, p = item.seq, item.command, (item.param1, item.param2, item.param3, item.param4)

    def bad(index: int, why: str) -> MissionError:
        return MissionError(seq, INVALID_PARAM[index], f"{item.name} {why}")

    if cmd not in COMMAND_NAMES:
        raise MissionError(seq, UNSUPPORTED, f"command {cmd} is not supported")
    if item.frame not in FRAMES:
        raise MissionError(seq, UNSUPPORTED_FRAME, f"{item.name}: frame {item.frame} is not "
                           "supported (GLOBAL[_INT], GLOBAL_RELATIVE_ALT[_INT], LOCAL_NED, "
                           "MISSION)")
    if cmd in POSITIONAL and item.frame == FRAME_MISSION:
        raise MissionError(seq, UNSUPPORTED_FRAME, f"{item.name} needs a position frame, "
                           "not MISSION")
    if any(math.isinf(v) for v in p) or math.isinf(item.z):
        raise MissionError(seq, INVALID, f"{item.name} has an infinite field")
    if cmd in POSITIONAL and not _set(item.z):
        raise bad(6, "depth (z) is not set")
    if cmd in POSITIONAL and item.frame in GLOBAL_FRAMES:
        if abs(item.x) > 900_000_000:
            raise bad(4, f"latitude {item.x * 1e-7:g} deg is out of range")
        if abs(item.y) > 1_800_000_000:
            raise bad(5, f"longitude {item.y * 1e-7:g} deg is out of range")
    if cmd == NAV_WAYPOINT:
        if _set(p[0]) and p[0] < 0:
            raise bad(0, f"hold time {p[0]:g} s is negative")
        if _set(p[1]) and p[1] < 0:
            raise bad(1, f"acceptance radius {p[1]:g} m is negative")
    elif cmd == NAV_LOITER_TURNS:
        if not (_set(p[0]) and p[0] > 0):
            raise bad(0, f"turns {p[0]:g} must be positive")
        if not (_set(p[2]) and p[2] != 0):
            raise bad(2, f"radius {p[2]:g} m must be non-zero (negative: counter-clockwise)")
    elif cmd == NAV_LOITER_TIME:
        if not (_set(p[0]) and p[0] >= 0):
            raise bad(0, f"time {p[0]:g} s must be zero or positive")
    elif cmd in (NAV_DELAY, CONDITION_DELAY):
        if not (_set(p[0]) and p[0] >= 0):
            raise bad(0, f"delay {p[0]:g} s must be zero or positive (time of day is not "
                      "supported)")
    elif cmd == CONDITION_YAW:
        if not _set(p[0]):
            raise bad(0, "angle is not set")
        if _set(p[1]) and p[1] < 0:
            raise bad(1, f"rate {p[1]:g} deg/s is negative")
        if p[2] not in (-1.0, 0.0, 1.0):
            raise bad(2, f"direction {p[2]:g} is not -1, 0 or 1")
        if p[3] not in (0.0, 1.0):
            raise bad(3, f"relative {p[3]:g} is not 0 or 1")
    elif cmd == DO_CHANGE_SPEED:
        if not (_set(p[1]) and (p[1] > 0 or p[1] in (-1.0, -2.0))):
            raise bad(1, f"speed {p[1]:g} m/s must be positive (-1: no change, -2: default)")
    elif cmd == TILT_PERMIT:
        if p[0] not in (0.0, 1.0):
            raise bad(0, f"permit {p[0]:g} is not 0 (level) or 1 (tilt allowed)")
        for k, v in enumerate(p[1:] + (float(item.x), float(item.y), item.z), start=1):
            if _set(v) and v != 0.0:
                raise bad(k, f"{'param2 param3 param4 x y z'.split()[k - 1]} {v:g} is not "
                          "used: 0 or unset")
    elif cmd == DO_JUMP:
        if not (_set(p[0]) and p[0] >= 0 and p[0] == int(p[0])):
            raise bad(0, f"target {p[0]:g} is not an item number")
        if not (_set(p[1]) and p[1] >= -1 and p[1] == int(p[1])):
            raise bad(1, f"repeat count {p[1]:g} is not -1 (forever) or a count")


def check_mission(items: list[MissionItem]) -> None:
    """Checks across items (after each was checked): sequence numbers and jump targets."""
    for i, item in enumerate(items):
        if item.seq != i:
            raise MissionError(i, INVALID_SEQUENCE, f"sequence number {item.seq}, expected {i}")
        if item.command == DO_JUMP:
            target = int(item.param1)
            if target >= len(items) or target == i:
                raise MissionError(i, INVALID_PARAM[0], f"DO_JUMP target {target} is not "
                                   f"another item of this mission (0 ... {len(items) - 1})")


def local_position(item: MissionItem, origin: Origin) -> tuple[float, float, float]:
    """The item's position in local NED (m). Depth: altitude negative below the surface."""
    if item.frame == FRAME_LOCAL_NED:
        return item.x / LOCAL_SCALE, item.y / LOCAL_SCALE, item.z
    x, y, _ = ned_from_geodetic(origin, math.radians(item.x * 1e-7),
                                math.radians(item.y * 1e-7), 0.0)
    z = -item.z if item.frame in RELATIVE_FRAMES else origin.alt - item.z
    return x, y, z


def check_position(item: MissionItem, origin: Origin, max_dist: float) -> None:
    """A positional item must lie within ``max_dist`` of the origin and not above the water."""
    if item.command not in POSITIONAL:
        return
    x, y, z = local_position(item, origin)
    dist = math.hypot(x, y)
    if not dist <= max_dist:
        raise MissionError(item.seq, INVALID_PARAM[4], f"{item.name} is {dist / 1000:.3g} km "
                           f"from the origin (limit MIS_MAX_DIST {max_dist:g} m)")
    if z < 0.0:
        raise MissionError(item.seq, INVALID_PARAM[6], f"{item.name} is {-z:.3g} m above the "
                           "surface (altitude must be 0 or negative: depth)")
