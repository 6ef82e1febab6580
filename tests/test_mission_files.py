"""Mission files (QGC WPL 110, QGroundControl .plan) and the vehicle's stored copy."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from autopilot.core import mission as mi
from autopilot.links.mission_file import (
    MissionFileError,
    MissionStore,
    format_plan,
    format_wpl,
    load_mission_file,
    parse_plan,
    parse_wpl,
)
from tests.test_mission_flight import SQUARE
from tests.test_mission_protocol import HELIX, same

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", ["paper-helix.waypoints", "square.plan", "square.waypoints",
                                  "level-survey-leg.waypoints"])
def test_shipped_missions_load_and_pass_the_vehicle_checks(name: str) -> None:
    items = load_mission_file(ROOT / "missions" / name)
    for it in items:
        mi.check_item(it)
    mi.check_mission(items)


def test_wpl_and_plan_round_trip_every_field() -> None:
    items = load_mission_file(HELIX) + [
        mi.MissionItem(5, mi.FRAME_MISSION, mi.DO_JUMP, 0, 1, 2.0, 3.0, 0, 0, 0, 0, 0.0),
        mi.MissionItem(6, mi.FRAME_MISSION, mi.TILT_PERMIT, 0, 1, 0.0, 0, 0, 0, 0, 0, 0.0)]
    assert same(parse_wpl(format_wpl(items), "x"), items)
    assert same(parse_plan(format_plan(items), "x"), items)
    assert same(parse_wpl(format_wpl(SQUARE), "x"), SQUARE)  # LOCAL_NED: metres x 1e4
    # .plan numbers DO_JUMP targets by doJumpId (seq + 1 here), WPL by sequence number
    doc = json.loads(format_plan(items))
    assert doc["mission"]["items"][5]["params"][0] == 3.0
    assert doc["mission"]["items"][0]["params"][3] == 0.0
    assert doc["mission"]["items"][4]["params"][3] is None  # NaN is null in JSON


@pytest.mark.parametrize(("text", "message"), [
    ("QGC WPL 100\n", "x.waypoints:1: expected the header 'QGC WPL 110', got 'QGC WPL 100'"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\n", "x.waypoints:2: expected 12 fields"),
    ("QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\t25\t-100\t-1\t1\n",
     "x.waypoints:2: seq 1, expected 0"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t25\t-100\tdeep\t1\n",
     "x.waypoints:2: z (altitude) 'deep' is not a number"),
    ("QGC WPL 110\n0\t0\t3\t16.5\t0\t0\t0\t0\t25\t-100\t-1\t1\n",
     "x.waypoints:2: command '16.5' is not an integer"),
    ("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\tnan\t-100\t-1\t1\n",
     "x.waypoints:2: x (latitude) is NaN"),
])
def test_malformed_wpl_names_line_and_field(text: str, message: str) -> None:
    with pytest.raises(MissionFileError) as exc:
        parse_wpl(text, "x.waypoints")
    assert str(exc.value).startswith(message)


@pytest.mark.parametrize(("doc", "message"), [
    ('{"fileType": "Plan", "mission": {"items": [}',
     "p.plan:1:44: not valid JSON (Expecting value)"),
    ('{"fileType": "Fence"}', "p.plan: not a QGroundControl plan"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem"}]}}',
     "p.plan: mission.items[0]: ComplexItem items (survey"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "params": [1]}]}}',
     "p.plan: mission.items[0].params: expected 7 values, got 1"),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "params": '
     '[0,0,0,0,"a",0,0], "frame": 3, "command": 16, "autoContinue": true}]}}',
     "p.plan: mission.items[0].params[4]: expected a number or null, got \"a\""),
    ('{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", "params": '
     '[9,0,0,0,0,0,0], "frame": 2, "command": 177, "autoContinue": true, "doJumpId": 1}]}}',
     "p.plan: mission.items[0]: DO_JUMP to doJumpId 9, which no item has"),
])
def test_malformed_plan_names_the_place(doc: str, message: str) -> None:
    with pytest.raises(MissionFileError) as exc:
        parse_plan(doc, "p.plan")
    assert str(exc.value).startswith(message)


def test_store_survives_a_corrupt_file_with_the_previous_copy(tmp_path: Path) -> None:
    store = MissionStore(tmp_path / "mission.json")
    assert store.load() == ([], None)
    first, second = load_mission_file(HELIX), SQUARE
    store.save(first)
    store.save(second)  # the first is now the backup
    assert same(store.load()[0], second)
    # a half-written main file (power cut while an editor saved it): the backup is used
    text = store.path.read_text()
    store.path.write_text(text[: len(text) // 2])
    items, warning = store.load()
    assert same(items, first)
    assert warning is not None and "unreadable" in warning and "previous copy" in warning
    # saving again does not replace the good backup with the corrupt file
    store.save(second)
    assert same(store._read(store.backup), first)
    # NaN survives the JSON store
    assert math.isnan(store.load()[0][7].param4)
