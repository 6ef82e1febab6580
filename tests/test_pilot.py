"""Pilot sticks in ALT_HOLD, POSHOLD and ACRO (autopilot/vehicle/pilot.py), ArduSub's
conventions: the heave stick is a climb rate, POSHOLD's sticks move the held pose, ACRO's
sticks are body rates (issue 17)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autopilot.links.mavlink.rc_input import RcInput
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.pilot import (
    PilotInput,
    PilotSettings,
    climb_rate,
    shaped,
    velocity_command,
)
from tests.mavclient import mavutil
from tests.test_failsafe import Rig
from tests.test_mavlink_guided import dive_to, guided_armed

ml = mavutil.mavlink
S = PilotSettings(speed_up=0.5, speed_dn=0.0, speed_xy=0.4, yaw_rate=0.5, deadband=0.1)


@given(st.floats(-1.0, 1.0), st.floats(0.0, 0.5), st.floats(0.0, 0.9))
def test_shaped_stick_is_continuous_odd_and_bounded(stick: float, db: float, e: float) -> None:
    out = shaped(stick, db, e)
    assert -1.0 <= out <= 1.0
    assert shaped(-stick, db, e) == -out
    if abs(stick) <= db:
        assert out == 0.0
    else:  # from the deadband's edge u = (|s| - db) / (1 - db), then (1 - e) u + e u^3
        u = (abs(stick) - db) / (1 - db)
        assert out == pytest.approx(math.copysign((1 - e) * u + e * u**3, stick))
        assert abs(out) <= u + 1e-12  # expo only ever softens the stick


def test_expo_softens_the_centre_and_keeps_full_stick() -> None:
    assert shaped(1.0, 0.0, 0.5) == 1.0 and shaped(-1.0, 0.1, 0.5) == -1.0
    assert shaped(0.5, 0.0, 0.5) == pytest.approx(0.5 * 0.5 + 0.5 * 0.125)  # 0.3125
    # in MANUAL the surge force at half stick follows the same curve (MAN_GAIN 0.5 of the
    # surge authority at full stick)
    forces = {}
    for e in (0.0, 0.5):
        r = Rig(MAN_EXPO=e)
        r.armed_in(Mode.MANUAL)
        r.v.pilot_input(0.5, 0.0, 0.0, 0.0, r.plant.t)
        r.step()
        forces[e] = float(r.v.loop.geom.B[0] @ r.v.last_thrust)
    assert forces[0.5] / forces[0.0] == pytest.approx(0.3125 / 0.5, rel=1e-9)


def test_climb_rates_and_body_to_ned_velocities() -> None:
    assert climb_rate(1.0, S) == 0.5  # full down: PILOT_SPEED_DN 0 means PILOT_SPEED_UP
    assert climb_rate(-1.0, S) == -0.5
    assert climb_rate(0.05, S) == 0.0  # inside the deadband
    assert climb_rate(0.55, S) == pytest.approx(0.25)  # halfway past the deadband
    fast_down = PilotSettings(0.5, 1.0, 0.4, 0.5, 0.1)
    assert climb_rate(1.0, fast_down) == 1.0 and climb_rate(-1.0, fast_down) == -0.5
    # heading east (psi = 90 deg): forward stick is +east, right stick is +south
    v = velocity_command(PilotInput(x=1.0, y=0.0, z=0.0, r=0.0), math.pi / 2, S, True)
    assert v[0] == pytest.approx(0.0, abs=1e-12) and v[1] == pytest.approx(0.4)
    assert np.isnan(v[[2, 3, 4, 5]]).all()
    v = velocity_command(PilotInput(x=0.0, y=1.0, z=0.0, r=-1.0), math.pi / 2, S, True)
    assert v[0] == pytest.approx(-0.4) and v[1] == pytest.approx(0.0, abs=1e-12)
    assert v[5] == -0.5
    # ALT_HOLD: only heave is a velocity; the pilot drives surge and sway as forces
    v = velocity_command(PilotInput(x=1.0, y=1.0, z=1.0, r=1.0), 0.0, S, False)
    assert v[2] == 0.5 and np.isnan(v[[0, 1, 3, 4, 5]]).all()


def stick(rig: Rig, seconds: float, **axes: float) -> None:
    for _ in range(int(round(seconds / 0.01))):
        rig.v.pilot_input(axes.get("x", 0.0), axes.get("y", 0.0), axes.get("z", 0.0),
                          axes.get("r", 0.0), rig.plant.t, axes.get("roll", 0.0),
                          axes.get("pitch", 0.0))
        rig.step()


def test_alt_hold_heave_stick_is_a_climb_rate_and_neutral_holds() -> None:
    """Full down stick for 10 s at PILOT_SPEED_UP 0.5 m/s (DN 0 = UP) sinks about 5 m (less
    the reference model's acceleration to 0.5 m/s at REF_AMAX 0.3 m/s^2: 0.42 m); released,
    the vehicle brakes (another 0.42 m) and holds the depth it stopped at."""
    r = Rig()
    r.armed_in(Mode.ALT_HOLD)
    r.run(2.0)
    z0 = r.plant.eta[2]
    stick(r, 10.0, z=1.0)
    sunk = r.plant.eta[2] - z0
    assert 4.3 < sunk < 5.1, sunk
    stick(r, 15.0)  # neutral: brake, then hold
    z_hold = r.plant.eta[2]
    stick(r, 10.0)
    assert abs(r.plant.eta[2] - z_hold) < 0.01
    assert r.plant.eta[2] - z0 < sunk + 0.6  # braked: at most the stopping distance more
    # rising stops at the surface instead of commanding the vehicle out of the water
    stick(r, 25.0, z=-1.0)
    assert r.v._target[2] >= 0.0 and r.plant.eta[2] > -0.05


def test_poshold_sticks_move_the_held_pose_along_the_heading() -> None:
    r = Rig()
    r.armed_in(Mode.POSHOLD)
    r.run(1.0)
    start = r.plant.eta.copy()
    stick(r, 10.0, x=1.0)  # forward at PILOT_SPEED_XY 0.5 m/s along psi = 0 (north)
    stick(r, 10.0)
    moved = r.plant.eta - start
    assert 4.0 < moved[0] < 5.6 and abs(moved[1]) < 0.05 and abs(moved[2]) < 0.05, moved
    held = r.plant.eta.copy()
    stick(r, 5.0)
    assert np.linalg.norm(r.plant.eta[:3] - held[:3]) < 0.01
    stick(r, 4.0, r=1.0)  # yaw stick: MAN_YAW_RATE 0.5 rad/s for 4 s, less the ramps
    stick(r, 6.0)
    assert 1.2 < r.plant.eta[5] - start[5] < 2.1


def test_acro_holds_body_rates_where_manual_turns_on_the_munk_moment() -> None:
    """The report: in MANUAL, forward stick with a little lateral stick turns the vehicle
    (the Munk moment of sway and surge beats the yaw damping; it turned about 34 deg/s).
    ACRO holds the body rates at zero instead: the same sticks for 10 s keep the heading,
    roll and pitch within 0.5 deg."""
    turned = {}
    for mode in (Mode.MANUAL, Mode.ACRO):
        r = Rig()
        r.armed_in(mode)
        r.run(1.0)
        psi0 = r.plant.eta[5]
        stick(r, 10.0, x=1.0, y=0.2)
        turned[mode] = math.degrees(r.plant.eta[5] - psi0)
        if mode == Mode.ACRO:
            assert np.abs(np.degrees(r.plant.eta[3:5])).max() < 0.5
            assert r.plant.nu[0] > 0.5  # the pilot's forward force does drive it
    assert abs(turned[Mode.MANUAL]) > 100.0, turned
    assert abs(turned[Mode.ACRO]) < 0.5, turned


def test_acro_sticks_are_body_rates_and_neutral_holds_the_attitude() -> None:
    """Yaw stick full for 5 s: r = ACRO_Y_RATE 0.5 rad/s; the rate reference slews at REF_DWMAX
    0.5 rad/s^2, so 1 s to full rate, losing 0.25 rad: 2.25 rad in 5 s. Roll stick 0.55 (0.5
    past the 0.1 deadband) for 2 s: 0.25 rad/s, slewing in and out symmetrically, so the
    attitude target moves by exactly 0.25 x 2 = 0.5 rad. At neutral ACRO holds that roll (it
    does not level as STABILIZE does)."""
    r = Rig()
    r.armed_in(Mode.ACRO)
    r.run(1.0)
    psi0 = r.plant.eta[5]
    stick(r, 5.0, r=1.0)
    assert r.plant.nu[5] == pytest.approx(0.5, abs=0.01)
    assert r.plant.eta[5] - psi0 == pytest.approx(2.25, abs=0.03)
    stick(r, 3.0)
    psi1 = r.plant.eta[5]
    stick(r, 5.0)
    assert abs(r.plant.nu[5]) < 1e-3 and abs(r.plant.eta[5] - psi1) < math.radians(0.1)
    stick(r, 2.0, roll=0.55)
    stick(r, 10.0)
    assert r.v.last_ref is not None
    assert r.v.last_ref.eta[3] == pytest.approx(0.5, abs=1e-9)
    stick(r, 10.0)
    assert r.plant.eta[3] == pytest.approx(0.5, abs=math.radians(1.0))
    assert abs(r.plant.eta[4]) < math.radians(0.5)


def test_stack_alt_hold_and_poshold_follow_manual_control(stack, figure) -> None:
    """The report's tries over MAVLink: 5 s of full down stick in ALT_HOLD (was 0.00 m), then
    5 s of forward stick in POSHOLD (was 0.00 m)."""
    s, gcs = stack(speedup=2.0)
    guided_armed(gcs)
    at = dive_to(gcs, 0.5)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, int(Mode.ALT_HOLD), 0).result == 0

    def hold_stick(seconds: float, x: int, z: int) -> None:
        end = time.monotonic() + seconds / 2.0  # speedup 2
        while time.monotonic() < end:
            gcs.mav.manual_control_send(1, x, 0, z, 0, 0)
            gcs.c.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)

    hold_stick(5.0, 0, 0)  # z = 0: full down
    hold_stick(3.0, 0, 500)
    down = gcs.recv("LOCAL_POSITION_NED")
    assert 1.5 < down.z - at.z < 3.0, (at.z, down.z)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, int(Mode.POSHOLD), 0).result == 0
    yaw = gcs.recv("ATTITUDE").yaw
    hold_stick(5.0, 1000, 500)
    hold_stick(3.0, 0, 500)
    fwd = gcs.recv("LOCAL_POSITION_NED")
    along = (fwd.x - down.x) * math.cos(yaw) + (fwd.y - down.y) * math.sin(yaw)
    assert 1.5 < along < 3.2 and abs(fwd.z - down.z) < 0.05, (along, fwd.z, down.z)
    figure(f"pilot sticks over MAVLink: ALT_HOLD 5 s full down stick {down.z - at.z:.2f} m "
           f"deeper; POSHOLD 5 s full forward stick {along:.2f} m along the heading")


def test_stack_acro_holds_the_heading_that_manual_loses(stack, figure) -> None:
    """The report's try over MAVLink, in MANUAL and then in ACRO: forward stick with a little
    lateral stick (x 1000, y 200) for 4 s of simulated time at 2x. MANUAL turns on the Munk
    moment (about 34 deg/s in the report); ACRO, entered from that turn and left at neutral
    until it has braked it (yaw rate under 0.002 rad/s), holds the body rates at zero under
    the same sticks. Then ACRO's roll
    from MANUAL_CONTROL's t axis (enabled_extensions bit 1): half stick past the deadband."""
    s, gcs = stack(speedup=2.0)
    turned = {}
    for mode in (Mode.MANUAL, Mode.ACRO):
        assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, int(mode), 0).result == 0
        if mode == Mode.MANUAL:
            assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        else:  # at neutral in ACRO first, until it has braked the turn left from MANUAL
            end = time.monotonic() + 10.0
            while time.monotonic() < end:
                gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)
                a = gcs.c.recv_match(type="ATTITUDE", blocking=True, timeout=0.05)
                if a is not None and abs(a.yawspeed) < 0.002:
                    break
        att0 = gcs.recv("ATTITUDE")
        yaw0 = att0.yaw
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            gcs.mav.manual_control_send(1, 1000, 200, 500, 0, 0)
            gcs.c.recv_match(type="ATTITUDE", blocking=True, timeout=0.05)
        att = gcs.recv("ATTITUDE")
        turned[mode] = math.degrees(math.atan2(math.sin(att.yaw - yaw0),
                                               math.cos(att.yaw - yaw0)))
        if mode == Mode.ACRO:  # ACRO holds the attitude it was entered with (it does not level)
            assert max(abs(att.roll - att0.roll), abs(att.pitch - att0.pitch)) < \
                math.radians(1.0), (att0, att)
    assert abs(turned[Mode.MANUAL]) > 30.0, turned
    assert abs(turned[Mode.ACRO]) < 1.0, turned
    # ACRO roll from the t axis: 550 of 1000 is 0.5 past the 0.1 deadband: ACRO_RP_RATE 0.5
    # rad/s x 0.5 = 0.25 rad/s
    end = time.monotonic() + 1.0
    rates = []
    while time.monotonic() < end:
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0, 0, 2, 0, 550)
        m = gcs.c.recv_match(type="ATTITUDE", blocking=True, timeout=0.05)
        if m is not None:
            rates.append(m.rollspeed)
    assert max(rates) == pytest.approx(0.25, abs=0.03), max(rates)
    figure(f"ACRO over MAVLink: x 1000, y 200 for 4 s turned {turned[Mode.ACRO]:+.2f} deg "
           f"(MANUAL {turned[Mode.MANUAL]:+.1f} deg); t axis half stick rolled at "
           f"{max(rates):.3f} rad/s (0.25 asked)")


def test_rc_override_channels_map_and_refusals() -> None:
    rc = RcInput()
    # ArduSub's map: 3 throttle (up above 1500), 4 yaw, 5 forward, 6 lateral; 400 us = full
    assert rc.override([1500, 1500, 1100, 1700, 1900, 1300] + [0xFFFF] * 12) is None
    assert rc.axes() == (1.0, -0.5, 1.0, 0.5)  # full forward, half left, full down, half right
    # UINT16_MAX leaves a channel as it is; 0 releases it (neutral: no radio behind it)
    assert rc.override([0xFFFF, 0xFFFF, 0, 0xFFFF, 0xFFFF, 0xFFFF] + [0xFFFF] * 12) is None
    assert rc.axes() == (1.0, -0.5, 0.0, 0.5)
    # a value that is no pulse width: the whole message is refused, nothing changes
    why = rc.override([1500, 1500, 1500, 1500, 5000, 1500] + [0xFFFF] * 12)
    assert why is not None and "channel 5 value 5000" in why
    assert rc.axes() == (1.0, -0.5, 0.0, 0.5)
    # MANUAL_CONTROL is mirrored onto the same channels (RC_CHANNELS shows it)
    rc.from_manual(0.0, 0.25, -1.0, 0.0)
    assert rc.report()[2:6] == [1900, 1500, 1500, 1600] and rc.report()[11:] == [0xFFFF] * 7


def test_stack_rc_channels_override_drives_alt_hold(stack, figure) -> None:
    """ALT_HOLD from RC_CHANNELS_OVERRIDE (the way ArduSub scripts and mavros drive a sub):
    throttle 1100 us (full down) for 4 s sinks 2 m (0.5 m/s; the ramp in and the stop after
    are the same 0.42 m, so they cancel, as in the MANUAL_CONTROL test above); RC_CHANNELS
    reports the channels; a channel value of 5000 us is refused with a STATUSTEXT."""
    s, gcs = stack(speedup=2.0)
    guided_armed(gcs)
    at = dive_to(gcs, 0.5)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, int(Mode.ALT_HOLD), 0).result == 0
    hold = [0xFFFF] * 18
    down = [1500, 1500, 1100, 1500, 1500, 1500] + [0xFFFF] * 12
    rc = None
    end = time.monotonic() + 2.0  # 4 s simulated
    while time.monotonic() < end:
        gcs.mav.rc_channels_override_send(1, 1, *down)
        m = gcs.c.recv_match(type=["LOCAL_POSITION_NED", "RC_CHANNELS"], blocking=True,
                             timeout=0.05)
        if m is not None and m.get_type() == "RC_CHANNELS":
            rc = m
    assert rc is not None
    assert rc.chan3_raw == 1100 and rc.chan5_raw == 1500 and rc.chan12_raw == 0xFFFF
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        gcs.mav.rc_channels_override_send(1, 1, *(down[:2] + [1500] + down[3:]))
        gcs.c.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)
    sunk = gcs.recv("LOCAL_POSITION_NED").z - at.z
    assert 1.8 < sunk < 2.25, sunk  # + up to one 50 ms pass of the loop at 2x
    gcs.mav.rc_channels_override_send(1, 1, *([1500] * 4 + [5000] + hold[5:]))
    gcs.wait_text("RC_CHANNELS_OVERRIDE refused: channel 5 value 5000 us")
    figure(f"RC_CHANNELS_OVERRIDE in ALT_HOLD: 4 s of throttle 1100 us sank {sunk:.2f} m")
