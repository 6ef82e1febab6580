"""Commands ArduSub acts on, over MAVLink, with ArduSub's semantics (issue 17): NAV_LAND is
SURFACE, NAV_LOITER_UNLIM POSHOLD, CONDITION_YAW turns in GUIDED, DO_CHANGE_SPEED sets the
horizontal speed, DO_PAUSE_CONTINUE brakes and resumes, DO_SET_HOME moves home."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from autopilot.vehicle.modes import Mode
from tests.mavclient import mavutil
from tests.test_mavlink_guided import POS_ONLY, dive_to, guided_armed

ml = mavutil.mavlink


def goto(gcs, x: float, y: float, z: float) -> None:
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                               x, y, z, 0, 0, 0, 0, 0, 0, 0, 0)


def gps_origin(gcs):  # noqa: ANN001, ANN201
    """GPS_GLOBAL_ORIGIN, asked for (it streams only every 10 s)."""
    gcs.mav.command_long_send(1, 1, ml.MAV_CMD_REQUEST_MESSAGE, 0,
                              ml.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0)
    return gcs.recv("GPS_GLOBAL_ORIGIN")


def watch(gcs, seconds: float, kind: str = "LOCAL_POSITION_NED") -> list:
    """Simulated ``seconds`` of one telemetry message (the stack runs at 4x)."""
    out = []
    end = time.monotonic() + seconds / 4.0
    while time.monotonic() < end:
        gcs.beat()
        m = gcs.c.recv_match(type=kind, blocking=True, timeout=0.05)
        if m is not None:
            out.append(m)
    return out


def test_land_and_loiter_unlim_are_surface_and_poshold(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    assert gcs.command(ml.MAV_CMD_NAV_LOITER_UNLIM).result == ml.MAV_RESULT_ACCEPTED
    assert gcs.heartbeat(cond=lambda h: h.custom_mode == Mode.POSHOLD)
    assert gcs.command(ml.MAV_CMD_NAV_LAND).result == ml.MAV_RESULT_ACCEPTED
    assert gcs.heartbeat(cond=lambda h: h.custom_mode == Mode.SURFACE)


def test_condition_yaw_in_guided(stack) -> None:
    s, gcs = stack(speedup=4.0)
    # outside GUIDED: refused with the reason
    assert gcs.command(ml.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0).result == ml.MAV_RESULT_DENIED
    guided_armed(gcs)
    dive_to(gcs, 0.5)
    # absolute 90 deg (east): reached through the reference model; position kept
    assert gcs.command(ml.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0).result == ml.MAV_RESULT_ACCEPTED
    att = watch(gcs, 12.0, "ATTITUDE")
    assert abs(att[-1].yaw - math.pi / 2) < 0.02, att[-1].yaw
    pos = gcs.recv("LOCAL_POSITION_NED")
    assert abs(pos.z - 0.5) < 0.02 and math.hypot(pos.x, pos.y) < 0.05
    # relative 45 deg anticlockwise: 45 deg
    assert gcs.command(ml.MAV_CMD_CONDITION_YAW, 45, 0, -1, 1).result == ml.MAV_RESULT_ACCEPTED
    att = watch(gcs, 10.0, "ATTITUDE")
    assert abs(att[-1].yaw - math.pi / 4) < 0.02, att[-1].yaw
    # out of range: FAILED, as ArduSub
    assert gcs.command(ml.MAV_CMD_CONDITION_YAW, 400, 0, 1, 0).result == ml.MAV_RESULT_FAILED


def test_change_speed_then_pause_and_continue_in_guided(stack, figure) -> None:
    """DO_CHANGE_SPEED 0.2 m/s, then a target 3 m north: flown at 0.2 m/s (the reference
    model's limit would be 0.5). Paused on the way: it brakes through the reference model's
    velocity loop (bandwidth k = 4 REF_W_LIN = 2.4 rad/s, stopping distance 2 v / k = 2 x 0.2
    / 2.4 = 0.167 m; the acceleration, 0.2 k / 2 = 0.24 m/s^2 at most, stays within REF_AMAX)
    and holds where it stops; continued: it reaches the target."""
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    start = dive_to(gcs, 0.5)
    assert gcs.command(ml.MAV_CMD_DO_CHANGE_SPEED, 1, 0.2, -1).result == ml.MAV_RESULT_ACCEPTED
    goto(gcs, start.x + 3.0, start.y, 0.5)
    fly = watch(gcs, 8.0)
    top = max(math.hypot(m.vx, m.vy) for m in fly)
    assert 0.18 < top < 0.215, top
    assert gcs.command(ml.MAV_CMD_DO_PAUSE_CONTINUE, 0).result == ml.MAV_RESULT_ACCEPTED
    t_pause = gcs.recv("LOCAL_POSITION_NED")
    held = watch(gcs, 8.0)
    stop = held[len(held) // 2:]
    spread = max(abs(m.x - stop[0].x) for m in stop)
    # + up to one telemetry period (0.1 s at 0.2 m/s) between the pause and the sample read
    assert spread < 0.005 and stop[0].x - t_pause.x < 0.167 + 0.02, \
        (spread, stop[0].x - t_pause.x)
    assert stop[0].x < start.x + 2.5  # really stopped short of the target
    assert gcs.command(ml.MAV_CMD_DO_PAUSE_CONTINUE, 1).result == ml.MAV_RESULT_ACCEPTED
    done = gcs.recv("LOCAL_POSITION_NED", 40, cond=lambda m: abs(m.x - start.x - 3.0) < 0.01
                    and abs(m.vx) < 0.005)
    assert abs(done.z - 0.5) < 0.02
    # -2: back to REF_VMAX (0.5 m/s): the way back is faster
    assert gcs.command(ml.MAV_CMD_DO_CHANGE_SPEED, 1, -2, -1).result == ml.MAV_RESULT_ACCEPTED
    goto(gcs, start.x, start.y, 0.5)
    back = max(math.hypot(m.vx, m.vy) for m in watch(gcs, 8.0))
    assert back > 0.4, back
    # a speed that is not one
    assert gcs.command(ml.MAV_CMD_DO_CHANGE_SPEED, 1, 50, -1).result == ml.MAV_RESULT_FAILED
    figure(f"DO_CHANGE_SPEED 0.2 m/s: flown at {top:.3f} m/s; DO_PAUSE_CONTINUE: stopped "
           f"{(stop[0].x - t_pause.x) * 100:.1f} cm after the pause, held within "
           f"{spread * 1000:.1f} mm; -2: {back:.2f} m/s")


def test_set_home_here_and_at_a_position(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    at = dive_to(gcs, 0.5)

    def ack_and_home() -> tuple[int, Any]:
        """The ACK and the HOME_POSITION the autopilot broadcasts on the change, just before
        its ACK (both kept: waiting for the ACK alone would drop it, and the next periodic one
        is up to 5 s of simulation away)."""
        ack, home = None, None
        while ack is None:
            m = gcs.recv(["COMMAND_ACK", "HOME_POSITION"])
            if m.get_type() == "HOME_POSITION":
                home = m
            elif m.command == ml.MAV_CMD_DO_SET_HOME:
                ack = m
        return ack.result, home

    gcs.mav.command_long_send(1, 1, ml.MAV_CMD_DO_SET_HOME, 0, 1, 0, 0, 0, 0, 0, 0)
    result, home = ack_and_home()
    assert result == ml.MAV_RESULT_ACCEPTED
    assert np.allclose([home.x, home.y, home.z], [at.x, at.y, at.z], atol=0.01)
    origin = gps_origin(gcs)
    # COMMAND_INT (degE7; COMMAND_LONG's float32 latitude resolves only about 0.2 m here):
    # 1e-5 deg north of the origin, 2 m deep. The WGS-84 meridian radius at 25.65 deg N is
    # a (1 - e^2) / (1 - e^2 sin^2 lat)^1.5 = 6,347,372 m, so 1.108 m north.
    def set_home_int(frame: int, alt: float) -> tuple[int, Any]:
        gcs.mav.command_int_send(1, 1, frame, ml.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0,
                                 origin.latitude + 100, origin.longitude, alt)
        return ack_and_home()

    amsl = origin.altitude * 1e-3 - 2.0
    result, home = set_home_int(ml.MAV_FRAME_GLOBAL, amsl)
    assert result == ml.MAV_RESULT_ACCEPTED
    assert abs(home.x - 1.1078) < 0.005 and abs(home.y) < 0.005 and abs(home.z - 2.0) < 0.005
    # relative frame: altitude -3 m from the origin's, 3 m deep
    result, home = set_home_int(ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -3.0)
    assert result == ml.MAV_RESULT_ACCEPTED
    assert abs(home.x - 1.1078) < 0.005 and abs(home.z - 3.0) < 0.005
    # RTL now goes to the new home's x, y (at the current depth)
    assert gcs.command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == ml.MAV_RESULT_ACCEPTED
    back = gcs.recv("LOCAL_POSITION_NED", 40, cond=lambda m: abs(m.x - home.x) < 0.01
                    and abs(m.y - home.y) < 0.01)
    assert abs(back.z - 0.5) < 0.05
    assert gcs.command(ml.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 95.0, 0, 0).result == \
        ml.MAV_RESULT_DENIED


def test_a_far_position_velocity_setpoint_is_flown_within_the_limits(stack, figure) -> None:
    """SET_POSITION_TARGET_LOCAL_NED 4 m away with velocity 0, sent once: it was a step the
    controller flew at full thrust (1.06 m/s); now a target flown at the reference model's
    limits (REF_VMAX 0.5 m/s), reached, and held (a single far setpoint does not time out as
    a stream does)."""
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    start = dive_to(gcs, 0.5)
    pos_vel = 0b110111000000  # position and velocity valid
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, pos_vel,
                                               start.x + 4.0, start.y, 0.5, 0, 0, 0,
                                               0, 0, 0, 0, 0)
    fly = watch(gcs, 14.0)
    top = max(math.hypot(m.vx, m.vy) for m in fly)
    assert top < 0.52, top
    done = gcs.recv("LOCAL_POSITION_NED", 30, cond=lambda m: abs(m.x - start.x - 4.0) < 0.01
                    and abs(m.vx) < 0.005)
    assert abs(done.z - 0.5) < 0.02
    figure(f"far GUIDED position+velocity setpoint (4 m): flown at {top:.2f} m/s at most "
           "(was 1.06 m/s), reached and held")


def test_reposition_reads_the_altitude_in_the_command_int_frame(stack) -> None:
    """DO_REPOSITION as COMMAND_INT: a relative frame's altitude is from the surface (as
    mission items), MAV_FRAME_GLOBAL's is AMSL (the origin is at 0 m here); it read AMSL in
    every frame before. An unsupported frame is refused."""
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    origin = gps_origin(gcs)

    def reposition(frame: int, alt: float) -> int:
        gcs.mav.command_int_send(1, 1, frame, ml.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0,
                                 float("nan"), origin.latitude, origin.longitude, alt)
        return gcs.recv("COMMAND_ACK", cond=lambda a: a.command == ml.MAV_CMD_DO_REPOSITION
                        ).result

    assert reposition(ml.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, -0.8) == ml.MAV_RESULT_ACCEPTED
    at = gcs.recv("LOCAL_POSITION_NED", 40, cond=lambda m: abs(m.z - 0.8) < 0.01
                  and abs(m.vz) < 0.005)
    assert math.hypot(at.x, at.y) < 0.02
    amsl = origin.altitude * 1e-3 - 0.4
    assert reposition(ml.MAV_FRAME_GLOBAL_INT, amsl) == ml.MAV_RESULT_ACCEPTED
    gcs.recv("LOCAL_POSITION_NED", 40, cond=lambda m: abs(m.z - 0.4) < 0.01
             and abs(m.vz) < 0.005)
    assert reposition(ml.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, -1.0) == ml.MAV_RESULT_DENIED


def test_telemetry_ardusub_ground_stations_read(stack) -> None:
    """SCALED_PRESSURE2 (ArduSub's external depth sensor, where BlueOS and QGC read depth):
    1013.25 + rho g z / 100 hPa (fresh water, 98.07 hPa per metre; 1062.28 at 0.5 m).
    NAV_CONTROLLER_OUTPUT toward a GUIDED target 2 m east: bearing 90 deg, distance 2 m."""
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    at = dive_to(gcs, 0.5)
    sp2 = gcs.recv("SCALED_PRESSURE2")
    z = gcs.recv("LOCAL_POSITION_NED").z  # next to it (still settling: < 2 mm apart)
    assert abs(sp2.press_abs - (1013.25 + 1000 * 9.80665 * z / 100)) < 0.2, (sp2.press_abs, z)
    nco = gcs.recv("NAV_CONTROLLER_OUTPUT")
    assert nco.wp_dist == 0 and abs(nco.alt_error) < 0.01
    goto(gcs, at.x, at.y + 2.0, 0.5)
    nco = gcs.recv("NAV_CONTROLLER_OUTPUT", cond=lambda n: n.wp_dist == 2)
    assert nco.target_bearing == 90 and abs(nco.nav_roll) < 1 and abs(nco.nav_pitch) < 1
