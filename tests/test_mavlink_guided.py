"""GUIDED setpoints in every frame, stream timeout, RTL / reposition, SURFACE, pilot input,
COMMAND_INT, several endpoints, the .tlog, and reboot, against the running stack."""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from tests.mavclient import Gcs, free_udp_port, mavutil
from tests.processes import BIN, Proc
from tests.test_mavlink import ArduSubGuided

ml = mavutil.mavlink
POS_ONLY = 0b110111111000  # position valid, velocity/acceleration/yaw/yaw rate ignored


def guided_armed(gcs: Gcs) -> None:
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, ArduSubGuided, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0


def settle_at(gcs: Gcs, target: np.ndarray, tol: float = 0.01, timeout: float = 30) -> object:
    return gcs.recv("LOCAL_POSITION_NED", timeout, cond=lambda m: np.linalg.norm(
        np.array([m.x, m.y, m.z]) - target) < tol and abs(m.vx) + abs(m.vy) + abs(m.vz) < 0.01)


def dive_to(gcs: Gcs, depth: float) -> object:
    """GUIDED position setpoint straight down to ``depth``; returns the settled sample."""
    start = gcs.recv("LOCAL_POSITION_NED")
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                               start.x, start.y, depth, 0, 0, 0, 0, 0, 0, 0, 0)
    return settle_at(gcs, np.array([start.x, start.y, depth]), tol=0.01, timeout=40)


def test_body_offset_frame_and_global_int(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    start = gcs.recv("LOCAL_POSITION_NED")
    # LOCAL_OFFSET_NED: 0.5 m down from where we are
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_OFFSET_NED, POS_ONLY,
                                               0, 0, 0.5, 0, 0, 0, 0, 0, 0, 0, 0)
    here = np.array([start.x, start.y, start.z + 0.5])
    settle_at(gcs, here)
    att = gcs.recv("ATTITUDE")
    # BODY_FRD 1 m forward: along the heading psi, in NED (level: R = Rz(psi))
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_BODY_FRD, POS_ONLY,
                                               1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    fwd = here + np.array([math.cos(att.yaw), math.sin(att.yaw), 0.0])
    settle_at(gcs, fwd, tol=0.02)
    # GLOBAL_RELATIVE_ALT_INT: back to the origin's lat/lon at 0.8 m depth (alt -0.8 m)
    gcs.mav.set_position_target_global_int_send(
        0, 1, 1, ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POS_ONLY, 256514000, -1002895000, -0.8,
        0, 0, 0, 0, 0, 0, 0, 0)
    settle_at(gcs, np.array([0.0, 0.0, 0.8]), tol=0.02, timeout=40)


def test_velocity_stream_timeout_holds_the_pose(stack) -> None:
    # At 0.5 m depth, a velocity-only stream (0.2 m/s north) that stops: after GUID_TIMEOUT =
    # 1 s of vehicle time the vehicle says so, stops (velocity 0 through the reference model,
    # acceleration limit 0.3 m/s^2: about 0.2^2 / (2 * 0.3) = 7 cm and more for the filter's
    # lag), and holds where it stopped.
    s, gcs = stack(speedup=2.0)
    guided_armed(gcs)
    dive_to(gcs, 0.5)
    last = None
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED,
                                                   0b110111000111, 0, 0, 0, 0.2, 0, 0,
                                                   0, 0, 0, 0, 0)
        m = gcs.c.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)
        last = m or last
    while (m := gcs.c.recv_match(type="LOCAL_POSITION_NED", blocking=False)) is not None:
        last = m  # the freshest sample when the stream stopped (<= 0.1 s wall old)
    assert last is not None and last.vx > 0.15  # cruising at the commanded 0.2 m/s
    assert "stream lost" in gcs.wait_text("GUIDED: setpoint stream lost", timeout=5)
    held = gcs.recv("LOCAL_POSITION_NED", 20, cond=lambda m: abs(m.vx) < 0.002
                    and m.x > last.x)
    # It kept going for the 1 s timeout (0.2 m), then stopped: velocity filter bandwidth
    # k = 4 w = 2.4 rad/s, stopping distance 0.2 * 2 / 2.4 = 0.17 m; the fresh sample may lag
    # by up to 0.2 s of vehicle time (0.04 m).
    assert 0.3 <= held.x - last.x <= 0.45
    later = gcs.recv("LOCAL_POSITION_NED", 10, cond=lambda m: m.time_boot_ms
                     > held.time_boot_ms + 3000)
    assert abs(later.x - held.x) < 0.005 and abs(later.vx) < 0.01


def test_rtl_reposition_and_surface(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    # DO_REPOSITION as COMMAND_INT: lat/lon in degE7, alt MSL (origin height 0 -> -0.6 m)
    gcs.mav.command_int_send(1, 1, ml.MAV_FRAME_GLOBAL, ml.MAV_CMD_DO_REPOSITION, 0, 0,
                             -1, 0, 0, math.nan, 256514090, -1002895000, -0.6)
    ack = gcs.recv("COMMAND_ACK", cond=lambda m: m.command == ml.MAV_CMD_DO_REPOSITION)
    assert ack.result == ml.MAV_RESULT_ACCEPTED
    # 90e-7 deg of latitude north = 9e-6 * pi / 180 * R_N (6,347,38x m) = 0.9971 m
    settle_at(gcs, np.array([0.9971, 0.0, 0.6]), tol=0.01, timeout=40)
    assert gcs.command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ml.MAV_RESULT_ACCEPTED
    settle_at(gcs, np.array([0.0, 0.0, 0.6]), tol=0.01, timeout=40)  # home, same depth
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 9, 0).result == 0  # SURFACE
    gcs.wait_text("surfaced: thrust off", timeout=30)
    servo = gcs.recv("SERVO_OUTPUT_RAW", cond=lambda m: True)
    servo = gcs.recv("SERVO_OUTPUT_RAW")
    assert [servo.servo1_raw, servo.servo5_raw, servo.servo6_raw] == [1500] * 3


def test_manual_control_drives_the_thrusters_open_loop(stack) -> None:
    # MANUAL: full forward stick x = 1000 -> a pure surge force of MAN_GAIN times the surge
    # authority, 0.5 * 35 * 4 |cos 24.81 deg| = 63.54 N, no controller in between; the
    # thrusts are B^-1 (63.54, 0, 0, 0, 0, 0) (the mixer, tested in test_allocation), shown
    # as 1500 + 400 T / 35 us.
    geom = config.thruster_geometry(ParamSet())
    surge = 0.5 * 35 * 4 * math.cos(math.radians(24.81))
    expected = [round(1500 + 400 * t / 35) for t in geom.B_inv @ np.array([surge, 0, 0, 0, 0, 0])]
    s, gcs = stack(speedup=1.0)
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    pwm = None
    end = time.monotonic() + 5
    while time.monotonic() < end:
        gcs.mav.manual_control_send(1, 1000, 0, 500, 0, 0)
        m = gcs.c.recv_match(type="SERVO_OUTPUT_RAW", blocking=True, timeout=0.1)
        if m is not None and m.servo1_raw != 1500:
            pwm = m
            break
    assert pwm is not None
    got = [pwm.servo1_raw, pwm.servo2_raw, pwm.servo3_raw, pwm.servo4_raw, pwm.servo5_raw,
           pwm.servo6_raw]
    assert np.abs(np.array(got) - np.array(expected)).max() <= 1, (got, expected)


def test_attitude_target_turns_the_vehicle(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    q = [math.cos(0.25), 0, 0, math.sin(0.25)]  # yaw 0.5 rad
    gcs.mav.set_attitude_target_send(0, 1, 1, 0b00000111, q, 0, 0, 0, 0)
    turning = gcs.recv("ATTITUDE_TARGET", 10, cond=lambda m: m.body_yaw_rate > 0.01)
    assert turning.type_mask == 0 and abs(turning.body_roll_rate) < 1e-9
    att = gcs.recv("ATTITUDE", 30, cond=lambda m: abs(m.yaw - 0.5) < 0.01
                   and abs(m.yawspeed) < 0.01)
    assert abs(att.roll) < 0.01 and abs(att.pitch) < 0.01
    # ATTITUDE_TARGET: the reference attitude the controller tracks (here reached: the
    # quaternion asked for) and its body rates (the reference at rest: zero)
    target = gcs.recv("ATTITUDE_TARGET", 5, cond=lambda m: abs(m.body_yaw_rate) < 1e-6)
    assert np.allclose(target.q, q, atol=1e-6), target.q
    assert 0.0 <= target.thrust <= 1.0


def test_two_endpoints_and_tlog(tmp_path: Path, stack) -> None:
    s, gcs = stack(sitl=False)
    s.ap.stop()  # type: ignore[union-attr]
    second = free_udp_port()
    tlog = tmp_path / "t.tlog"
    s.ap = Proc("uuv-autopilot", "--mavlink", f"udpin:127.0.0.1:{s.port}",
                "--mavlink", f"udpin:127.0.0.1:{second}", "--param-file", str(s.param_file),
                "--tlog", str(tlog))
    s.procs.append(s.ap)
    a, b = Gcs(s.port, 250), Gcs(second, 251)
    try:
        a.connect()
        b.connect()
        # a command from each is answered to that client only, with its own ACK
        ra = a.command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        rb = b.command(ml.MAV_CMD_GET_HOME_POSITION)
        assert ra.target_system == 250 and rb.target_system == 251
    finally:
        a.close()
        b.close()
    s.ap.stop()
    out = subprocess.run([str(BIN / "mavlogdump.py"), "--types", "HEARTBEAT", str(tlog)],
                         capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and out.stdout.count("HEARTBEAT") >= 2


def test_reboot_comes_back_disarmed_with_parameters(stack) -> None:
    s, gcs = stack(sitl=False)
    gcs.mav.param_set_send(1, 1, b"MAN_GAIN", 0.25, ml.MAV_PARAM_TYPE_REAL32)
    gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MAN_GAIN")
    assert gcs.command(ml.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == 0
    s.ap.wait_for("reboot requested")  # type: ignore[union-attr]
    s.ap.wait_for("stopped after")  # type: ignore[union-attr]
    time.sleep(1.0)
    hb = gcs.heartbeat(timeout=20)
    assert not hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.mav.param_request_read_send(1, 1, b"MAN_GAIN", -1)
    assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MAN_GAIN").param_value == 0.25


def test_alt_hold_keeps_depth_while_the_pilot_drives(stack) -> None:
    # ALT_HOLD at 0.5 m: forward stick (x = 600) drives surge open loop while the ANTSMC holds
    # depth and attitude: the vehicle moves forward (> 0.3 m) with depth within 2 cm, level.
    s, gcs = stack(speedup=2.0)
    guided_armed(gcs)
    at = dive_to(gcs, 0.5)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 2, 0).result == 0  # ALT_HOLD
    worst, moved = 0.0, 0.0
    end = time.monotonic() + 4.0
    while time.monotonic() < end:
        gcs.mav.manual_control_send(1, 600, 0, 500, 0, 0)
        m = gcs.c.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)
        if m is not None:
            worst = max(worst, abs(m.z - 0.5))
            moved = max(moved, m.x - at.x)
    att = gcs.recv("ATTITUDE")
    assert moved > 0.3 and worst < 0.02, (moved, worst)
    assert abs(att.roll) < 0.02 and abs(att.pitch) < 0.05


def test_tcp_endpoint_and_repeated_commands(tmp_path: Path, stack) -> None:
    s, gcs = stack(sitl=False)
    gcs.close()
    s.ap.stop()  # type: ignore[union-attr]
    port = free_udp_port()
    s.ap = Proc("uuv-autopilot", "--mavlink", f"tcpin:127.0.0.1:{port}", "--param-file",
                str(s.param_file))
    s.procs.append(s.ap)
    s.ap.wait_for("uuv-autopilot: node 10")
    c = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=249)
    try:
        hb = c.wait_heartbeat(timeout=10)
        assert hb is not None and hb.type == ml.MAV_TYPE_SUBMARINE
        # the same command twice (a GCS retrying with confirmation 1): same answer, no effect
        for confirmation in (0, 1):
            c.mav.command_long_send(1, 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, confirmation,
                                    0, 0, 0, 0, 0, 0, 0)
            ack = c.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
            assert ack is not None and ack.result == ml.MAV_RESULT_ACCEPTED
    finally:
        c.close()


def test_stabilize_holds_attitude_and_turns_with_the_pilot(stack) -> None:
    # STABILIZE: attitude held by the ANTSMC, heading follows the yaw stick at
    # r / 1000 * MAN_YAW_RATE = 0.5 * 0.5 = 0.25 rad/s through the reference model; heave is the
    # pilot's (stick neutral = no force), so the positively buoyant vehicle rises.
    s, gcs = stack(speedup=2.0)
    guided_armed(gcs)
    dive_to(gcs, 1.0)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 0, 0).result == 0  # STABILIZE
    samples = []
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        gcs.mav.manual_control_send(1, 0, 0, 500, 500, 0)
        m = gcs.c.recv_match(type=["ATTITUDE", "LOCAL_POSITION_NED"], blocking=True,
                             timeout=0.05)
        if m is not None:
            samples.append(m)
    att = [m for m in samples if m.get_type() == "ATTITUDE"]
    pos = [m for m in samples if m.get_type() == "LOCAL_POSITION_NED"]
    late = att[len(att) // 2:]
    rate = np.median([m.yawspeed for m in late])
    assert rate == pytest.approx(0.25, rel=0.2)
    assert max(abs(m.roll) for m in late) < 0.02 and max(abs(m.pitch) for m in late) < 0.02
    assert pos[-1].z < 1.0 - 0.02  # rising: depth is not held in STABILIZE
