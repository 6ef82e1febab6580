"""Mission files: QGC WPL 110 text, QGroundControl ``.plan`` JSON, and the vehicle's own copy.

QGC WPL 110 (MAVProxy ``wp save``/``wp load``, Mission Planner): a ``QGC WPL 110`` header,
then one item per line, tab separated: seq, current, frame, command, param1-4, x, y, z,
autocontinue; global x/y in degrees. ``.plan`` (QGroundControl): JSON, ``mission.items`` of
``SimpleItem`` with ``params`` [p1 ... p7] (null = NaN) and ``doJumpId`` numbering, which
DO_JUMP's param1 refers to (converted to and from sequence numbers here).

Items come out as ``MissionItem`` with MISSION_ITEM_INT's integer x/y (degE7; local metres
x 1e4; the MISSION frame's param5/6 rounded). A malformed file is refused with the file, the
line (or JSON path) and the field named.

``MissionStore`` keeps the accepted mission across restarts: JSON with the exact fields,
written atomically; the previous copy stays as ``.bak`` and is used when the main file is
missing or corrupt (half-written, edited by hand).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.core import mission as mi
from autopilot.core.mission import MissionItem
from autopilot.links.atomic_file import write_atomic

WPL_HEADER = "QGC WPL 110"
WPL_FIELDS = ("seq", "current", "frame", "command", "param1", "param2", "param3", "param4",
              "x (latitude)", "y (longitude)", "z (altitude)", "autocontinue")
STORE_FORMAT = "uuv-autopilot mission 1"


class MissionFileError(ValueError):
    pass


def _xy_to_int(frame: int, value: float) -> int:
    if frame in mi.GLOBAL_FRAMES:
        return int(round(value * 1e7))
    if frame == mi.FRAME_LOCAL_NED:
        return int(round(value * mi.LOCAL_SCALE))
    return int(round(value))


def _xy_to_float(frame: int, value: int) -> float:
    if frame in mi.GLOBAL_FRAMES:
        return value * 1e-7
    if frame == mi.FRAME_LOCAL_NED:
        return value / mi.LOCAL_SCALE
    return float(value)


def _number(text: str, where: str, field: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise MissionFileError(f"{where}: {field} {text!r} is not a number") from None
    if math.isinf(v):
        raise MissionFileError(f"{where}: {field} is infinite")
    return v


def _integer(text: str, where: str, field: str, lo: int, hi: int) -> int:
    v = _number(text, where, field)
    if v != v or v != int(v) or not lo <= v <= hi:
        raise MissionFileError(f"{where}: {field} {text!r} is not an integer in {lo} ... {hi}")
    return int(v)


# -- QGC WPL 110 ------------------------------------------------------------------------------
def parse_wpl(text: str, source: str) -> list[MissionItem]:
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        first = lines[0].strip() if lines else ""
        raise MissionFileError(f"{source}:1: expected the header {WPL_HEADER!r}, got {first!r}")
    items: list[MissionItem] = []
    for lineno, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        where = f"{source}:{lineno}"
        f = raw.split("\t") if "\t" in raw else raw.split()
        f = [x.strip() for x in f]
        if len(f) != 12:
            raise MissionFileError(f"{where}: expected 12 fields ({', '.join(WPL_FIELDS)}), "
                                   f"got {len(f)}")
        seq = _integer(f[0], where, "seq", 0, 65535)
        if seq != len(items):
            raise MissionFileError(f"{where}: seq {seq}, expected {len(items)}")
        frame = _integer(f[2], where, "frame", 0, 255)
        p = [_number(f[i], where, WPL_FIELDS[i]) for i in range(4, 11)]
        for i in (4, 5):
            if p[i] != p[i]:
                raise MissionFileError(f"{where}: {WPL_FIELDS[i + 4]} is NaN")
        try:
            x, y = _xy_to_int(frame, p[4]), _xy_to_int(frame, p[5])
            if not (-2**31 <= x < 2**31 and -2**31 <= y < 2**31):
                raise OverflowError
        except OverflowError:
            raise MissionFileError(f"{where}: x/y out of range for frame {frame}") from None
        items.append(MissionItem(seq, frame, _integer(f[3], where, "command", 0, 65535),
                                 _integer(f[1], where, "current", 0, 1),
                                 _integer(f[11], where, "autocontinue", 0, 1),
                                 p[0], p[1], p[2], p[3], x, y, p[6]))
    return items


def _g(v: float) -> str:
    """Shortest text that reads back as the same value; a float32 value (everything that came
    over MAVLink) as its float32 shortest form: 0.1f prints as 0.1, not 0.10000000149011612."""
    if v != v:
        return "nan"
    f = np.float32(v)
    return str(f) if float(f) == v else repr(float(v))


def format_wpl(items: list[MissionItem]) -> str:
    rows = [WPL_HEADER]
    for it in items:
        rows.append("\t".join([
            str(it.seq), str(it.current), str(it.frame), str(it.command), _g(it.param1),
            _g(it.param2), _g(it.param3), _g(it.param4), f"{_xy_to_float(it.frame, it.x):.8f}",
            f"{_xy_to_float(it.frame, it.y):.8f}", _g(it.z), str(it.autocontinue)]))
    return "\n".join(rows) + "\n"


# -- QGroundControl .plan ---------------------------------------------------------------------
def _field(obj: Any, key: str, where: str, kind: type | tuple[type, ...]) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise MissionFileError(f"{where}: missing {key!r}")
    v = obj[key]
    if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
        raise MissionFileError(f"{where}.{key}: expected {getattr(kind, '__name__', kind)}, "
                               f"got {json.dumps(v)[:40]}")
    return v


def parse_plan(text: str, source: str) -> list[MissionItem]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{source}:{exc.lineno}:{exc.colno}: not valid JSON "
                               f"({exc.msg})") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: not a QGroundControl plan (fileType is not 'Plan')")
    mission = _field(doc, "mission", source, dict)
    raw_items = _field(mission, "items", f"{source}: mission", list)
    items: list[MissionItem] = []
    jump_ids: dict[int, int] = {}
    for i, raw in enumerate(raw_items):
        where = f"{source}: mission.items[{i}]"
        kind = _field(raw, "type", where, str)
        if kind != "SimpleItem":
            raise MissionFileError(f"{where}: {kind} items (survey, corridor scan, ...) are "
                                   "not supported; save the plan with simple items")
        params = _field(raw, "params", where, list)
        if len(params) != 7:
            raise MissionFileError(f"{where}.params: expected 7 values, got {len(params)}")
        p: list[float] = []
        for k, v in enumerate(params):
            if v is None:
                p.append(math.nan)
            elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                p.append(float(v))
            else:
                raise MissionFileError(f"{where}.params[{k}]: expected a number or null, got "
                                       f"{json.dumps(v)[:40]}")
        frame = _field(raw, "frame", where, int)
        command = _field(raw, "command", where, int)
        if "doJumpId" in raw:
            jump_ids[_field(raw, "doJumpId", where, int)] = i
        if p[4] != p[4] or p[5] != p[5]:
            p[4], p[5] = 0.0, 0.0  # QGC writes null x/y for items without a position
        items.append(MissionItem(i, frame, command, 0,
                                 int(_field(raw, "autoContinue", where, bool)), p[0], p[1],
                                 p[2], p[3], _xy_to_int(frame, p[4]), _xy_to_int(frame, p[5]),
                                 0.0 if p[6] != p[6] else p[6]))
    for i, it in enumerate(items):
        if it.command == mi.DO_JUMP:
            target = jump_ids.get(int(it.param1)) if it.param1 == it.param1 else None
            if target is None:
                raise MissionFileError(f"{source}: mission.items[{i}]: DO_JUMP to doJumpId "
                                       f"{it.param1:g}, which no item has")
            items[i] = dataclasses.replace(it, param1=float(target))
    return items


def format_plan(items: list[MissionItem], home: tuple[float, float, float] = (0.0, 0.0, 0.0)
                ) -> str:
    def num(v: float) -> float | None:
        return None if v != v else v

    out = []
    for it in items:
        p1 = it.param1 + 1 if it.command == mi.DO_JUMP else it.param1
        out.append({"type": "SimpleItem", "autoContinue": bool(it.autocontinue),
                    "command": it.command, "doJumpId": it.seq + 1, "frame": it.frame,
                    "params": [num(p1), num(it.param2), num(it.param3), num(it.param4),
                               _xy_to_float(it.frame, it.x), _xy_to_float(it.frame, it.y),
                               num(it.z)]})
    doc = {"fileType": "Plan", "groundStation": "uuv-mission", "version": 1,
           "mission": {"version": 2, "firmwareType": 0, "vehicleType": 12,
                       "cruiseSpeed": 0.5, "hoverSpeed": 0.5, "items": out,
                       "plannedHomePosition": list(home)},
           "geoFence": {"version": 2, "circles": [], "polygons": []},
           "rallyPoints": {"version": 2, "points": []}}
    return json.dumps(doc, indent=2) + "\n"


# -- by file name -----------------------------------------------------------------------------
def load_mission_file(path: str | os.PathLike[str]) -> list[MissionItem]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(f"{path}: cannot read mission file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise MissionFileError(f"{path}: not a text mission file") from None
    if str(path).endswith(".plan") or text.lstrip().startswith("{"):
        return parse_plan(text, str(path))
    return parse_wpl(text, str(path))


def save_mission_file(path: str | os.PathLike[str], items: list[MissionItem]) -> None:
    text = format_plan(items) if str(path).endswith(".plan") else format_wpl(items)
    write_atomic(path, text)


# -- the vehicle's stored mission -------------------------------------------------------------
def default_store_file() -> Path:
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "uuv-autopilot" / "mission.json"


class MissionStore:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.backup = path.with_name(path.name + ".bak")

    def _read(self, path: Path) -> list[MissionItem]:
        doc = json.loads(path.read_text(encoding="utf-8"), parse_constant=float)
        if not isinstance(doc, dict) or doc.get("format") != STORE_FORMAT:
            raise ValueError(f"not a {STORE_FORMAT!r} file")
        items = [MissionItem.from_dict(d) for d in doc["items"]]
        for i, it in enumerate(items):
            if it.seq != i:
                raise ValueError(f"item {i} has sequence number {it.seq}")
        return items

    def load(self) -> tuple[list[MissionItem], str | None]:
        """(items, warning). No file: an empty mission; a bad file: the backup, reported."""
        if not self.path.exists() and not self.backup.exists():
            return [], None
        try:
            return self._read(self.path), None
        except (OSError, ValueError, KeyError, TypeError) as exc:
            problem = f"{self.path}: {getattr(exc, 'strerror', None) or exc}"
        try:
            items = self._read(self.backup)
        except (OSError, ValueError, KeyError, TypeError):
            return [], f"stored mission unreadable ({problem}), no usable backup: no mission"
        return items, f"stored mission unreadable ({problem}): using the previous copy " \
                      f"{self.backup.name} ({len(items)} items)"

    def save(self, items: list[MissionItem]) -> None:
        doc = {"format": STORE_FORMAT, "items": [it.to_dict() for it in items]}
        text = json.dumps(doc, indent=1, allow_nan=True) + "\n"
        if self.path.exists():
            try:
                self._read(self.path)  # keep only a good copy as the backup
                os.replace(self.path, self.backup)
            except (OSError, ValueError, KeyError, TypeError):
                pass
        write_atomic(self.path, text)
