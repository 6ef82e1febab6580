"""Missions flown in AUTO on the two-process stack (lockstep SITL, currents off): every item
reached within its acceptance radius and reported in order, a DO_JUMP repeat, CONDITION_YAW,
RTL and NAV_LAND; pause and resume; a reference without steps."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core import mission as mi
from autopilot.core.mission import MissionItem
from autopilot.links.csv_log import read_csv
from tests.mavclient import Gcs, mavutil
from tests.test_mission_protocol import client, local_wp

ml = mavutil.mavlink
AUTO, POSHOLD = 3, 16
RADIUS = 0.1


def do(seq: int, cmd: int, *p: float) -> MissionItem:
    q = list(p) + [0.0] * (4 - len(p))
    return MissionItem(seq, mi.FRAME_MISSION, cmd, 0, 1, q[0], q[1], q[2], q[3], 0, 0, 0.0)


SQUARE = [
    local_wp(0, 0.0, 0.0, 1.0, hold=1.0),
    local_wp(1, 2.0, 0.0, 1.0, hold=1.0),
    do(2, mi.CONDITION_YAW, 90.0, 30.0, 1.0, 0.0),  # turn to east at 30 deg/s, clockwise
    local_wp(3, 2.0, 2.0, 1.5, hold=1.0),
    local_wp(4, 0.0, 2.0, 1.5, hold=1.0),
    do(5, mi.DO_JUMP, 1.0, 1.0),  # back to item 1, once
    MissionItem(6, mi.FRAME_MISSION, mi.NAV_RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0.0),
    MissionItem(7, mi.FRAME_LOCAL_NED, mi.NAV_LAND, 0, 1, 0, 0, 0, math.nan, 0, 0, 0.0),
]
# NAV items in the order they are reached: 0, 1, 3, 4, the jump, 1, 3, 4 again, RTL, LAND
EXPECTED_REACHED = [0, 1, 3, 4, 1, 3, 4, 6, 7]
# where each is: home is where the vehicle was armed (the origin, at the surface)
EXPECTED_AT = {0: (0, 0, 1.0), 1: (2, 0, 1.0), 3: (2, 2, 1.5), 4: (0, 2, 1.5), 6: (0, 0, 1.5),
               7: (0, 0, 0.0)}


def fast_position(gcs: Gcs) -> None:
    """LOCAL_POSITION_NED at 50 Hz wall, so the sample after ITEM_REACHED is the arrival."""
    gcs.command(ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20000)


def test_auto_flies_every_item_in_order(stack) -> None:
    # lockstep (speed-up 0): every step waits for the autopilot's answer, so the thrust log is
    # the controller's, not the timing of a loaded machine (paced mode holds a late command).
    # A generous SITL_LS_TMO (5 s) so that not even a stalled moment makes a step go unanswered.
    s, gcs = stack(sitl=False)
    s.start_sitl(0.0, "--set", "SITL_LS_TMO=5")
    s.ap.wait_for("ESC status healthy")  # type: ignore[union-attr]
    c = client(s.port)
    c.upload(SQUARE)
    c.close()
    fast_position(gcs)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    reached: list[int] = []
    yaw_after_turn = None
    while len(reached) < len(EXPECTED_REACHED):
        m = gcs.recv("MISSION_ITEM_REACHED", 60)
        reached.append(m.seq)
        pos = gcs.recv("LOCAL_POSITION_NED", 2)
        radius = RADIUS if m.seq in (0, 1, 3, 4) else 0.3  # RTL: MIS_RADIUS; LAND: surface
        target = np.array(EXPECTED_AT[m.seq])
        if m.seq == 7:  # surfaced: shallower than SURF_DEPTH (0.05 m)
            assert pos.z <= 0.05 + 0.01 and math.hypot(pos.x, pos.y) < RADIUS
        else:
            # the sample after the report: within the radius (plus 2 cm of travel in the
            # 20 ms of wall time, 0.16 s of vehicle time, that may pass before it)
            assert np.linalg.norm([pos.x, pos.y, pos.z] - target) <= radius + 0.02, (m.seq, pos)
        if m.seq == 3 and yaw_after_turn is None:
            yaw_after_turn = gcs.recv("ATTITUDE", 2).yaw
    assert reached == EXPECTED_REACHED
    # CONDITION_YAW 90 deg, then legs keep that heading (MIS_YAW_MODE 0)
    assert yaw_after_turn is not None and abs(yaw_after_turn - math.pi / 2) < 0.02
    cur = gcs.recv("MISSION_CURRENT", 5, cond=lambda m: m.mission_state == 5)  # COMPLETE
    assert cur.seq == 7 and cur.total == 8
    gcs.wait_text("Mission complete", 5)
    s.sitl.stop()  # type: ignore[union-attr]
    s.ap.stop()  # type: ignore[union-attr]
    assert "lockstep misses 0," in s.sitl.wait_for("simulated")  # type: ignore[union-attr]
    log = read_csv(s.tmp / "ap.csv")
    armed = np.isfinite(log["x_d"])
    # the reference never jumps: per step (0.01 s) at most MIS_SPEED * dt plus float noise,
    # which shows legs join at rest, without steps in position or velocity
    ref = np.stack([log[f"{a}_d"][armed] for a in ("x", "y", "z")], axis=1)
    assert np.abs(np.diff(ref, axis=0)).max() <= 0.5 * 0.01 + 1e-9
    # and the tracking error stays at millimetres all the way (currents off; measured in
    # lockstep: max 2.7 mm, RMS 1.4 mm) once the sliding surfaces are reached: the first 5 s
    # after arming are left out (reaching time 3.5 s in the paper scenario; a vehicle armed
    # while it bobs at the surface starts up to 16 mm off its at-rest reference)
    t = log["t"][armed]
    pos = np.stack([log[a][armed] for a in ("x", "y", "z")], axis=1)
    err = np.linalg.norm(pos - ref, axis=1)[t >= t[0] + 5.0]
    assert err.max() < 0.01, err.max()
    # no thrust spike at waypoints: per step every thruster changes by well under 1 N
    # (measured 0.19-0.21 N at most; a position step of 1 m would saturate a thruster, 35 N).
    # Judged, like the error, after the first 5 s: the arming transient of a vehicle that bobs
    # at the surface when armed reached 0.6-0.9 N in the first 0.2 s on some runs, before the
    # first leg had even started
    thrust = np.stack([log[f"T{i}"][armed] for i in range(1, 7)], axis=1)
    steps = np.abs(np.diff(thrust, axis=0)).max(axis=1)
    assert steps[t[1:] >= t[0] + 5.0].max() < 0.5


def test_pause_and_resume_continue_the_current_item(stack) -> None:
    s, gcs = stack(speedup=8.0)
    c = client(s.port)
    c.upload([local_wp(0, 0.0, 0.0, 1.0), local_wp(1, 3.0, 0.0, 1.0), local_wp(2, 3.0, 2.0, 1.0)])
    c.close()
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 0
    gcs.recv("LOCAL_POSITION_NED", 30, cond=lambda m: m.x > 1.0)  # on the way to item 1
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, POSHOLD, 0).result == 0
    paused = gcs.recv("MISSION_CURRENT", 5, cond=lambda m: m.mission_state == 4)  # PAUSED
    assert paused.seq == 1 and paused.mission_mode == 2
    held = gcs.recv("LOCAL_POSITION_NED", 30, cond=lambda m: abs(m.vx) < 0.005)
    assert 1.0 < held.x < 3.0  # stopped part-way, not at a waypoint
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0).result == 0
    # resumed at item 1 (not from the start: item 0 is not reported again)
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 1
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 2
    # DO_SET_MISSION_CURRENT back to 0 and MISSION_START from item 1
    assert gcs.command(ml.MAV_CMD_DO_SET_MISSION_CURRENT, 0).result == 0
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 0
    assert gcs.command(ml.MAV_CMD_MISSION_START, 1, 0).result == 0
    assert gcs.recv("MISSION_ITEM_REACHED", 60).seq == 1
    bad = gcs.command(ml.MAV_CMD_DO_SET_MISSION_CURRENT, 9)
    assert bad.result == ml.MAV_RESULT_DENIED
    gcs.wait_text("item 9 does not exist")


def test_auto_needs_a_mission(stack) -> None:
    s, gcs = stack(sitl=True, speedup=4.0)
    c = client(s.port)
    c.upload([])
    c.close()
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, AUTO, 0).result == ml.MAV_RESULT_DENIED
    gcs.wait_text("no mission loaded")
    assert gcs.command(ml.MAV_CMD_MISSION_START, 0, 0).result == ml.MAV_RESULT_DENIED
