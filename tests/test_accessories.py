"""Accessories and the joystick's buttons on the real stack (issue 17): a ground station's
joystick (MANUAL_CONTROL with button bits, as QGroundControl sends for ArduSub and ArduSub's
autotest drives it) arms, changes modes, steps the lights and the pilot gain and tilts the
camera; MAVProxy's ``servo set``, ``relay set``, ``motortest`` and ``long DO_GRIPPER`` drive the
outputs. Every output crosses the CAN bus as actuator.ArrayCommand to the SITL, which simulates
and logs it (``--accessory-log``)."""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from autopilot.vehicle.modes import Mode
from tests.conftest import BIN
from tests.mavclient import Gcs, mavutil

ml = mavutil.mavlink


def sitl_rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def last_command(rows: list[dict[str, str]], actuator: int) -> dict[str, str]:
    mine = [r for r in rows if int(r["actuator_id"]) == actuator]
    assert mine, f"actuator {actuator} never commanded: {rows[-5:]}"
    return mine[-1]


def joystick(gcs: Gcs, seconds: float, buttons: int = 0, rate: float = 20.0) -> float:
    """MANUAL_CONTROL at ``rate`` Hz with ``buttons`` held, sticks at neutral (z = 500); then
    one message with the buttons released. Returns the time they were held (s, wall)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, buttons)
        m = gcs.c.recv_match(blocking=True, timeout=1.0 / rate)
        if m is not None and m.get_type() == "STATUSTEXT":
            gcs._text(m)  # kept for wait_text
    held = time.monotonic() - t0
    gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)
    return held


def tap(gcs: Gcs, button: int) -> None:
    joystick(gcs, 0.1, 1 << button)
    joystick(gcs, 0.1)


def named(gcs: Gcs, name: str, cond: Callable[[float], bool] | None = None) -> float:
    m = gcs.recv("NAMED_VALUE_FLOAT", 5.0, cond=lambda m: m.name == name and (
        cond is None or cond(m.value)))
    return float(m.value)


def test_joystick_buttons_arm_modes_lights_gain_and_camera_tilt(stack, tmp_path: Path,
                                                                 figure) -> None:
    log = tmp_path / "accessories.csv"
    s, gcs = stack(sitl=False)
    s.start_sitl(2.0, "--accessory-log", str(log))
    assert s.ap is not None
    s.ap.wait_for("ESC status healthy")
    # ArduSub's default buttons: 6 arm, 2 depth hold, 14 lights brighter, 10 tilt up,
    # 12 gain down, 4 disarm
    tap(gcs, 2)
    gcs.heartbeat(cond=lambda m: m.custom_mode == Mode.ALT_HOLD)
    tap(gcs, 6)
    gcs.heartbeat(cond=lambda m: m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    for _ in range(2):
        tap(gcs, 14)
    # JS_LIGHTS_STEPS 8: two steps = 0.25; output 7 = 1100 + 0.25 x 800 = 1300 us
    assert named(gcs, "Lights1", lambda v: v > 0) == 0.25
    assert gcs.recv("SERVO_OUTPUT_RAW", cond=lambda m: m.servo7_raw == 1300).servo7_raw == 1300
    held = joystick(gcs, 0.5, 1 << 10)  # tilt up at MNT1_RC_RATE 60 deg/s while held
    joystick(gcs, 0.2)
    out = gcs.recv("SERVO_OUTPUT_RAW", cond=lambda m: m.servo8_raw > 1500)
    tilt = (out.servo8_raw - 1100) / 800 * 90 - 45  # -45 ... 45 deg over 1100 ... 1900 us
    # held for `held` s of wall clock, give or take one 20 Hz message at each end
    assert 60 * (held - 0.1) <= tilt <= 60 * (held + 0.1), (tilt, held)
    tap(gcs, 12)
    gcs.wait_text("#Gain is 75%")
    assert named(gcs, "PilotGain", lambda v: v < 1) == 0.75
    tap(gcs, 4)
    gcs.heartbeat(cond=lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    time.sleep(1.0)  # the tilt servo arrives (SITL_SRV_SLEW 2/s, sim time at 2x)
    rows = sitl_rows(log)
    # the SITL heard what the autopilot sent: lights (-0.4 = (1300 - 1000) / 500 - 1, at once)
    # and the camera tilt, which slewed to its command and arrived
    light = last_command(rows, 7)
    assert light["function"] == "lights" and float(light["command"]) == pytest.approx(-0.4,
                                                                                       abs=1e-3)
    assert float(light["position"]) == float(light["command"])
    cam = last_command(rows, 8)
    want = (out.servo8_raw - 1000) / 500 - 1
    assert float(cam["command"]) == pytest.approx(want, abs=2e-3)
    assert float(cam["position"]) == pytest.approx(float(cam["command"]), abs=1e-9)
    figure(f"joystick buttons over MAVLink: armed, ALT_HOLD, lights 1 at 25 % (1300 us), "
           f"camera tilt {tilt:.1f} deg after {held:.2f} s held, gain 75 %; the SITL's servo "
           f"arrived at {float(cam['position']):+.3f}")


def test_mavproxy_servo_relay_gripper_and_motor_test(stack, tmp_path: Path, figure) -> None:
    pexpect = pytest.importorskip("pexpect")
    log = tmp_path / "accessories.csv"
    s, gcs = stack(sitl=False)
    s.start_sitl(1.0, "--accessory-log", str(log), "--set", "RELAY1_PIN=30")
    assert s.ap is not None
    s.ap.wait_for("ESC status healthy")
    child = pexpect.spawn(str(BIN / "mavproxy.py"), [
        f"--master=udpout:127.0.0.1:{s.port}", "--nowait", "--source-system=250",
        "--default-modules=relay,cmdlong,param,mode"], encoding="utf-8", timeout=30,
        cwd=str(tmp_path))
    try:
        child.expect("MANUAL>")
        child.expect(r"Received \d+ parameters")
        for name, value in (("GRIP_ENABLE", 1), ("RELAY1_PIN", 30)):
            gcs.drain()  # idle through MAVProxy's start: room for the one PARAM_VALUE
            child.sendline(f"param set {name} {value}")
            gcs.recv("PARAM_VALUE", cond=lambda m, n=name, v=value: m.param_id == n
                     and m.param_value == v)
        child.sendline("servo set 11 1700")  # output 11: disabled, so it may be set
        child.expect("DO_SET_SERVO: ACCEPTED")
        child.sendline("servo set 7 1600")  # lights 1 drive output 7
        child.expect("DO_SET_SERVO: FAILED")
        child.expect("Servo: output 7 is already in use")  # said to MAVProxy, the sender
        child.sendline("relay set 0 1")  # relay instances are 0-based, as ArduPilot
        child.expect("DO_SET_RELAY: ACCEPTED")
        assert gcs.recv("RELAY_STATUS", cond=lambda m: m.on == 1).present == 1
        child.sendline("long DO_GRIPPER 0 1")
        child.expect("DO_GRIPPER: ACCEPTED")
        # thruster 2 at 75 %, 2 s: half of THR_MAX forward; SERVO_OUTPUT_RAW 1500 + 0.5 x 400
        child.sendline("motortest 2 0 75 2")
        child.expect("DO_MOTOR_TEST: ACCEPTED")
        t0 = time.monotonic()
        spin = gcs.recv("SERVO_OUTPUT_RAW", cond=lambda m: m.servo2_raw == 1700)
        assert (spin.servo1_raw, spin.servo3_raw) == (1500, 1500)
        gcs.recv("SERVO_OUTPUT_RAW", cond=lambda m: m.servo2_raw == 1500)
        ran = time.monotonic() - t0
        assert 1.5 < ran < 2.6, ran  # 2 s, seen at SERVO_OUTPUT_RAW's 4 Hz
        gcs.wait_text("Motor test finished")
        child.sendline("motortest 2 0 150 2")
        child.expect("DO_MOTOR_TEST: DENIED")
        child.expect("Motor test: throttle 150 % is not in 0 ... 100")
        assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, int(Mode.STABILIZE), 0).result == 0
        assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        child.sendline("motortest 2 0 75 2")
        child.expect("DO_MOTOR_TEST: TEMPORARILY_REJECTED")
        child.expect("Motor test: disarm first")
    finally:
        child.sendline("exit")
        child.close(force=True)
    time.sleep(1.0)  # the gripper's jaw arrives (SITL_SRV_SLEW 2/s: 0 -> 0.8 in 0.4 s)
    rows = sitl_rows(log)
    assert float(last_command(rows, 11)["command"]) == pytest.approx(0.4, abs=1e-3)  # 1700 us
    relay = last_command(rows, 30)
    assert relay["function"] == "relay 1" and float(relay["command"]) == 1.0
    grip = last_command(rows, 10)  # GRIP_GRAB 1900 us -> 0.8
    assert float(grip["command"]) == pytest.approx(0.8, abs=1e-3)
    assert float(grip["position"]) == pytest.approx(0.8, abs=1e-3)
    figure(f"MAVProxy: servo set, relay set, DO_GRIPPER over the CAN bus to the SITL; motortest "
           f"2 at 75 % for 2 s ran {ran:.2f} s; refused at 150 % and while armed")
