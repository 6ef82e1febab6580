"""The mission microservice against the running autopilot: round trips with pymavlink,
``uuv-mission``, MAVSDK ``mission_raw`` and MAVProxy ``wp``; protocol faults; restart."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from autopilot.core import mission as mi
from autopilot.core.mission import MissionItem
from autopilot.links.mission_file import load_mission_file, parse_wpl
from tests.conftest import run_cli
from tests.mavclient import Gcs, mavsdk_autopilot, mavutil
from tests.processes import BIN
from tools.mission_cli import MissionClient, TransferError

ml = mavutil.mavlink
ROOT = Path(__file__).resolve().parents[1]
HELIX = ROOT / "missions" / "paper-helix.waypoints"
MISSION = ml.MAV_MISSION_TYPE_MISSION


def local_wp(seq: int, x: float, y: float, z: float, hold: float = 0.0) -> MissionItem:
    return MissionItem(seq, mi.FRAME_LOCAL_NED, mi.NAV_WAYPOINT, 0, 1, hold, 0.1, 0.0,
                       math.nan, int(round(x * 1e4)), int(round(y * 1e4)), z)


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Field by field as the values travel: params and z are float32 in MISSION_ITEM_INT
    (0.1 in a file comes back as 0.1f), NaN equal to NaN (NaN travels as NaN: 'unset')."""
    def key(it: MissionItem) -> tuple[object, ...]:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else
                     float(np.float32(v)) if isinstance(v, float) else v
                     for v in it.to_dict().values())
    return [key(x) for x in a] == [key(x) for x in b]


def client(port: int) -> MissionClient:
    c = MissionClient(f"udpout:127.0.0.1:{port}", say=lambda s: None)
    c.connect()
    return c


def upload_at_speed(port: int, gcs: Gcs, mission: list[MissionItem], speed: float) -> None:
    """Upload ``mission`` and set MIS_SPEED (slow legs, so a test can act in the middle)."""
    c = client(port)
    c.upload(mission)
    c.close()
    gcs.mav.param_set_send(1, 1, b"MIS_SPEED", speed, ml.MAV_PARAM_TYPE_REAL32)
    gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "MIS_SPEED")


def test_upload_download_restart(stack) -> None:
    s, gcs = stack(sitl=False)
    r = run_cli("uuv-mission", "--url", f"udpout:127.0.0.1:{s.port}", "--quiet", "upload",
                str(HELIX))
    assert r.returncode == 0, r.stderr
    assert "uploaded 5 items" in r.stdout
    c = client(s.port)
    assert same(c.download(), load_mission_file(HELIX))
    cur = gcs.recv("MISSION_CURRENT", 5, cond=lambda m: m.total == 5)
    assert (cur.seq, cur.mission_state) == (0, 2)  # first item, NOT_STARTED
    c.close()
    # kill -9: the mission was on disk before the ACK; a new process restores it
    s.ap.kill()  # type: ignore[union-attr]
    s.start_autopilot()
    s.ap.wait_for("mission of 5 items restored")  # type: ignore[union-attr]
    c = client(s.port)
    assert same(c.download(), load_mission_file(HELIX))
    c.close()
    # uuv-mission list / download / clear
    r = run_cli("uuv-mission", "--url", f"udpout:127.0.0.1:{s.port}", "--quiet", "list")
    assert r.returncode == 0 and "NAV_LOITER_TURNS" in r.stdout and "5 items" in r.stdout
    out = s.tmp / "back.waypoints"
    r = run_cli("uuv-mission", "--url", f"udpout:127.0.0.1:{s.port}", "--quiet", "download",
                str(out))
    assert r.returncode == 0 and same(load_mission_file(out), load_mission_file(HELIX))
    r = run_cli("uuv-mission", "--url", f"udpout:127.0.0.1:{s.port}", "--quiet", "clear")
    assert r.returncode == 0
    c = client(s.port)
    assert c.download() == []
    c.close()


def test_malformed_file_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t0\t3\t16\t0\t0\t0\t0\t25.6\tabc\t-1\t1\n")
    r = run_cli("uuv-mission", "--url", "udpout:127.0.0.1:9", "upload", str(bad))
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"uuv-mission: error: {bad}:2: y (longitude) 'abc' is not a number"]
    r = run_cli("uuv-mission", "--url", "udpout:127.0.0.1:9", "upload", str(tmp_path / "no"))
    assert r.returncode == 2 and "cannot read mission file" in r.stderr


def test_tilt_permit_upload_and_refusal(stack, tmp_path: Path) -> None:
    # the per-leg tilt permit (MAV_CMD_USER_1, docs/missions.md) goes up and comes back as
    # uploaded; a permit other than 0 or 1 is refused by the vehicle (exit 1), naming the field
    s, gcs = stack(sitl=False)
    url = ("--url", f"udpout:127.0.0.1:{s.port}", "--quiet")
    survey = ROOT / "missions" / "level-survey-leg.waypoints"
    r = run_cli("uuv-mission", *url, "upload", str(survey))
    assert r.returncode == 0, r.stderr
    r = run_cli("uuv-mission", *url, "list")
    assert r.returncode == 0 and r.stdout.count("USER_1 (tilt permit)") == 2, r.stdout
    bad = tmp_path / "bad.waypoints"
    bad.write_text(survey.read_text().replace("31010\t1\t", "31010\t2\t"))
    r = run_cli("uuv-mission", *url, "upload", str(bad))
    assert r.returncode == 1, r.stderr
    assert "INVALID_PARAM1" in r.stderr, r.stderr
    gcs.wait_text("item 3: USER_1 (tilt permit) permit 2 is not 0 (level) or 1")
    c = client(s.port)
    assert same(c.download(), load_mission_file(survey))  # the refused upload kept it
    c.close()


def raw_upload_start(gcs: Gcs, count: int) -> object:
    gcs.mav.mission_count_send(1, 1, count, MISSION)
    return gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 5)


def send_item(gcs: Gcs, it: MissionItem) -> None:
    gcs.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, it.current,
                                  it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                  it.x, it.y, it.z, MISSION)


def ask(gcs: Gcs, send: Callable[[], None], kind: str, cond: Callable[[Any], bool]) -> Any:
    """Request with the ground station's usual retry (UDP may drop a datagram)."""
    for _ in range(3):
        send()
        try:
            return gcs.recv(kind, 1.5, cond=cond)
        except AssertionError:
            pass
    raise AssertionError(f"no {kind} after 3 requests")


def test_protocol_faults(stack) -> None:
    s, gcs = stack(sitl=False)
    c = client(s.port)
    old = [local_wp(0, 1.0, 0.0, 1.0), local_wp(1, 1.0, 1.0, 1.0)]
    c.upload(old)
    new = [local_wp(i, 0.5 * i, 0.0, 1.0) for i in range(3)]

    # a request dropped: the vehicle asks again after its 1.5 s item timeout
    req = raw_upload_start(gcs, 3)
    assert req.get_type() == "MISSION_REQUEST_INT" and req.seq == 0
    t0 = time.monotonic()
    again = gcs.recv("MISSION_REQUEST_INT", 4)
    assert again.seq == 0 and 1.0 < time.monotonic() - t0 < 2.5
    # an item sent out of order (2 instead of 0) is not taken: 0 is requested again
    send_item(gcs, new[2])
    assert gcs.recv("MISSION_REQUEST_INT", 2).seq == 0
    send_item(gcs, new[0])
    assert gcs.recv("MISSION_REQUEST_INT", 2).seq == 1
    # the same item twice: 1 is requested again, not 2
    send_item(gcs, new[0])
    assert gcs.recv("MISSION_REQUEST_INT", 2).seq == 1
    send_item(gcs, new[1])
    assert gcs.recv("MISSION_REQUEST_INT", 2).seq == 2
    send_item(gcs, new[2])
    assert gcs.recv("MISSION_ACK", 2).type == ml.MAV_MISSION_ACCEPTED
    assert same(c.download(), new)

    # the client stops mid-upload: 1 + 5 re-requests 1.5 s apart, then the upload fails
    raw_upload_start(gcs, 3)
    send_item(gcs, old[0])
    t0 = time.monotonic()
    asked = 0
    ack = None
    while ack is None:
        m = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 4)
        if m.get_type() == "MISSION_ACK":
            ack = m
        else:
            assert m.seq == 1
            asked += 1
    elapsed = time.monotonic() - t0
    assert asked == 6 and ack.type == ml.MAV_MISSION_OPERATION_CANCELLED
    assert 6 * 1.5 - 1.0 < elapsed < 6 * 1.5 + 2.0
    gcs.wait_text("no item 1 of 3 after 6 requests; previous mission kept")
    assert same(c.download(), new)

    # the ground station cancels: previous mission kept
    raw_upload_start(gcs, 3)
    gcs.mav.mission_ack_send(1, 1, ml.MAV_MISSION_OPERATION_CANCELLED, MISSION)
    gcs.wait_text("cancelled by the ground station at item 0 of 3")
    assert same(c.download(), new)

    # an item the vehicle cannot fly: refused with its number, previous mission kept
    takeoff = MissionItem(1, mi.FRAME_LOCAL_NED, 22, 0, 1, 0, 0, 0, 0, 0, 0, 1.0)
    with pytest.raises(TransferError, match="UNSUPPORTED"):
        c.upload([old[0], takeoff, old[1]])
    gcs.wait_text("item 1: command 22 is not supported")
    above = local_wp(1, 0.0, 0.0, -2.0)
    with pytest.raises(TransferError, match="INVALID_PARAM7"):
        c.upload([old[0], above])
    gcs.wait_text("item 1: NAV_WAYPOINT is 2 m above the surface")
    far = MissionItem(0, mi.FRAME_GLOBAL_INT, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, -1.0)
    with pytest.raises(TransferError, match="INVALID_PARAM5_X"):
        c.upload([far])  # lat/lon 0/0 is thousands of km from the origin
    jump = MissionItem(1, mi.FRAME_MISSION, mi.DO_JUMP, 0, 1, 7, 1, 0, 0, 0, 0, 0.0)
    with pytest.raises(TransferError, match="INVALID_PARAM1"):
        c.upload([old[0], jump])
    with pytest.raises(TransferError, match="NO_SPACE"):
        c.upload([local_wp(i, 0, 0, 1) for i in range(mi.MAX_ITEMS + 1)])
    assert same(c.download(), new)

    # count 1, 1000 (the whole round trip, every item back identical), then 0 = clear
    c.upload(old[:1])
    assert same(c.download(), old[:1])
    big = [local_wp(i, 0.01 * i, -0.01 * i, 1.0 + 0.001 * i, hold=i % 7) for i in range(1000)]
    c.upload(big)
    assert same(c.download(), big)
    c.upload([])
    assert c.download() == []

    # fence and rally: not supported, answered cleanly
    cnt = ask(gcs, lambda: gcs.mav.mission_request_list_send(1, 1, ml.MAV_MISSION_TYPE_FENCE),
              "MISSION_COUNT", lambda m: m.mission_type == 1)
    assert cnt.count == 0
    ack = ask(gcs, lambda: gcs.mav.mission_count_send(1, 1, 2, ml.MAV_MISSION_TYPE_RALLY),
              "MISSION_ACK", lambda m: m.mission_type == 2)
    assert ack.type == ml.MAV_MISSION_UNSUPPORTED
    # a legacy MISSION_REQUEST gets MISSION_ITEM_INT
    c.upload(old)
    gcs.mav.mission_request_send(1, 1, 1, MISSION)
    it = gcs.recv(["MISSION_ITEM_INT", "MISSION_ITEM"], 3)
    assert it.get_type() == "MISSION_ITEM_INT" and it.seq == 1 and it.y == old[1].y
    c.close()


def test_mavsdk_mission_raw_round_trip(stack) -> None:
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission_raw import mission_raw as mr

    s, gcs = stack(sitl=False)
    gcs.close()
    api_port = s.api_endpoint()
    with mavsdk_autopilot(api_port) as system:
        raw = mr.MissionRaw(system)
        items = load_mission_file(HELIX)
        sent = [mr.MissionItem(it.seq, it.frame, it.command, 1 if it.seq == 0 else 0,
                               it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                               it.x, it.y, it.z, 0) for it in items]
        raw.upload_mission(sent)
        back = raw.download_mission()
        fields = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2",
                  "param3", "param4", "x", "y", "z", "mission_type")

        def row(x: object) -> tuple[object, ...]:  # float fields as float32, as they travel
            vals = [getattr(x, f) for f in fields]
            return tuple("nan" if isinstance(v, float) and math.isnan(v) else
                         float(np.float32(v)) if isinstance(v, float) else v for v in vals)
        assert [row(b) for b in back] == [row(a) for a in sent]


def test_mavproxy_wp_load_and_list(stack, tmp_path: Path) -> None:
    pexpect = pytest.importorskip("pexpect")
    s, gcs = stack(sitl=False)
    gcs.close()
    child = pexpect.spawn(str(BIN / "mavproxy.py"), [
        f"--master=udpout:127.0.0.1:{s.port}", "--nowait", "--source-system=250",
        "--default-modules=wp,mode,misc"], encoding="utf-8", timeout=30, cwd=str(tmp_path))
    saved = tmp_path / "listed.waypoints"
    try:
        child.expect("MANUAL>")
        child.sendline(f"wp load {HELIX}")
        child.expect(r"Sent all 5 waypoints|Loaded 5 waypoints")
        child.expect("Mission accepted: 5 items")
        child.sendline("wp list")
        child.expect(r"Requesting 5 waypoints")
        child.expect(r"Saved 5 waypoints to ")
        child.sendline(f"wp save {saved}")
        child.expect(r"Saved 5 waypoints")
    finally:
        child.sendline("exit")
        child.close(force=True)
    # MAVProxy's own file keeps 6 decimals of a degree (0.11 m): x, y within 5 degE7
    listed, sent = parse_wpl(saved.read_text(), str(saved)), load_mission_file(HELIX)
    assert len(listed) == len(sent)
    for a, b in zip(listed, sent, strict=True):
        assert abs(a.x - b.x) <= 5 and abs(a.y - b.y) <= 5
        assert same([dataclasses.replace(a, x=b.x, y=b.y)], [b])
    # and the vehicle holds exactly what MAVProxy loaded from the file
    c = client(s.port)
    assert same(c.download(), load_mission_file(HELIX))
    c.close()


def test_set_gps_global_origin_moves_the_local_frame(stack) -> None:
    s, gcs = stack(sitl=False)
    # 0.001 deg north of the default origin (25.6514, -100.2895), 2 m above sea level
    gcs.mav.set_gps_global_origin_send(1, 256524000, -1002895000, 2000, 0)
    org = gcs.recv("GPS_GLOBAL_ORIGIN", 5, cond=lambda m: m.latitude == 256524000)
    assert (org.longitude, org.altitude) == (-1002895000, 2000)
    home = gcs.recv("HOME_POSITION", 10, cond=lambda m: m.latitude == 256524000)
    assert home.altitude == 2000  # home at the origin, on the surface
    gcs.mav.param_request_read_send(1, 1, b"NAV_ORIGIN_LAT", -1)
    p = gcs.recv("PARAM_VALUE", 5, cond=lambda m: m.param_id == "NAV_ORIGIN_LAT")
    assert p.param_value == pytest.approx(25.6524, abs=1e-5)  # stored (and saved) as a param
    assert "NAV_ORIGIN_LAT" in s.param_file.read_text()
    # an item 0.001 deg (111 m) north of the old origin is at x = 0 in the new frame: a
    # waypoint 2000 m south of it is refused by MIS_MAX_DIST against the new origin
    c = client(s.port)
    far = MissionItem(0, mi.FRAME_GLOBAL_RELATIVE_ALT_INT, mi.NAV_WAYPOINT, 0, 1, 0, 0, 0, 0,
                      256524000 - 181000, -1002895000, -1.0)
    with pytest.raises(TransferError, match="INVALID_PARAM5_X"):
        c.upload([far])
    gcs.wait_text("NAV_WAYPOINT is 2.01 km from the origin")  # 0.0181 deg x 111 km/deg
    c.close()
