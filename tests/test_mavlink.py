"""The MAVLink vehicle interface against the running two-process stack, with real clients:
pymavlink scripts, MAVProxy (driven with pexpect) and MAVSDK (4.x)."""

from __future__ import annotations

import math
import struct
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.core.reference import paper_helix
from autopilot.core.reference_model import planned_settling_time
from autopilot.links.csv_log import read_csv
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import REGISTRY, ParamSet
from sitl.metrics import compute_metrics
from sitl.simulation import simulate
from tests.mavclient import Gcs, mavsdk_autopilot, mavutil
from tests.processes import BIN

ml = mavutil.mavlink
ArduSubGuided, ArduSubPoshold, ArduSubManual = 4, 16, 19


def test_identity_heartbeat_and_version(stack) -> None:
    s, gcs = stack()
    hb = gcs.heartbeat(cond=lambda m: m.system_status == ml.MAV_STATE_STANDBY)
    assert (hb.type, hb.autopilot) == (ml.MAV_TYPE_SUBMARINE, ml.MAV_AUTOPILOT_GENERIC)
    assert hb.base_mode & ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == ArduSubManual and mavutil.mode_string_v10(hb) == "MANUAL"
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    for request in ((ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                    (ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):
        gcs.mav.command_long_send(1, 1, request[0], 0, request[1], 0, 0, 0, 0, 0, 0)
        v = gcs.recv("AUTOPILOT_VERSION")
        caps = v.capabilities
        for bit in (ml.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, ml.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                    ml.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                    ml.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                    ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
                    ml.MAV_PROTOCOL_CAPABILITY_MISSION_INT):
            assert caps & bit
    # TIMESYNC: answered with our ts1 echoed
    gcs.mav.timesync_send(0, 123456789)
    ts = gcs.recv("TIMESYNC", cond=lambda m: m.ts1 == 123456789)
    assert ts.tc1 > 0
    # unknown command: UNSUPPORTED at once
    assert gcs.command(31999).result == ml.MAV_RESULT_UNSUPPORTED


def test_telemetry_is_consistent(stack) -> None:
    s, gcs = stack()
    by_time: dict[str, dict[int, object]] = {"LOCAL_POSITION_NED": {}, "GLOBAL_POSITION_INT": {}}
    while True:  # a pair from the same navigation sample
        m = gcs.recv(list(by_time))
        by_time[m.get_type()][m.time_boot_ms] = m
        common = set(by_time["LOCAL_POSITION_NED"]) & set(by_time["GLOBAL_POSITION_INT"])
        if common:
            t = common.pop()
            pos, glob = by_time["LOCAL_POSITION_NED"][t], by_time["GLOBAL_POSITION_INT"][t]
            break
    # Disarmed at the free surface: released at rest from z = 0, the buoyancy spring
    # (equilibrium z_eq = -H (1 - W / B) = -14.05 mm) with damping keeps z in [2 z_eq, 0].
    assert -0.0285 <= pos.z <= 0.0005
    # GLOBAL_POSITION_INT from the origin parameters: lat 25.6514, lon -100.2895
    assert glob.lat == pytest.approx(256514000, abs=20) and glob.lon == pytest.approx(
        -1002895000, abs=20)
    assert glob.relative_alt == pytest.approx(-pos.z * 1000, abs=3)
    press = gcs.recv("SCALED_PRESSURE")
    assert press.press_abs == pytest.approx(1013.25, abs=0.5)  # at the surface: 1 atm
    servo = gcs.recv("SERVO_OUTPUT_RAW")
    assert [servo.servo1_raw, servo.servo6_raw] == [1500, 1500]  # disarmed: zero thrust
    sys_status = gcs.recv("SYS_STATUS")
    assert sys_status.onboard_control_sensors_health & ml.MAV_SYS_STATUS_SENSOR_GPS
    esc = gcs.recv("ESC_TELEMETRY_1_TO_4")
    assert list(esc.voltage) == [1600] * 4  # ESC_VOLT 16 V in cV
    for name in ("ATTITUDE", "ATTITUDE_QUATERNION", "BATTERY_STATUS", "VFR_HUD",
                 "EXTENDED_SYS_STATE", "SYSTEM_TIME", "ACTUATOR_OUTPUT_STATUS"):
        gcs.recv(name)
    gcs.mav.command_long_send(1, 1, ml.MAV_CMD_REQUEST_MESSAGE, 0,
                              ml.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, 0, 0, 0, 0, 0, 0)
    origin = gcs.recv("GPS_GLOBAL_ORIGIN")
    assert (origin.latitude, origin.longitude) == (256514000, -1002895000)
    assert gcs.command(ml.MAV_CMD_GET_HOME_POSITION).result == ml.MAV_RESULT_ACCEPTED
    gcs.recv("HOME_POSITION")


def rate(gcs: Gcs, name: str, seconds: float = 2.0) -> float:
    gcs.recv(name)
    t0, n = time.monotonic(), 0
    while time.monotonic() - t0 < seconds:
        m = gcs.c.recv_match(type=name, blocking=True, timeout=0.3)
        n += m is not None
    return n / seconds


def test_message_interval_changes_a_stream(stack) -> None:
    s, gcs = stack()
    assert rate(gcs, "ATTITUDE") == pytest.approx(10, rel=0.3)  # default 10 Hz
    ack = gcs.command(ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_ATTITUDE, 500_000)
    assert ack.result == ml.MAV_RESULT_ACCEPTED
    assert rate(gcs, "ATTITUDE", 3.0) == pytest.approx(2, rel=0.35)
    gcs.mav.request_data_stream_send(1, 1, ml.MAV_DATA_STREAM_EXTRA1, 20, 1)
    assert rate(gcs, "ATTITUDE") == pytest.approx(20, rel=0.3)


def test_parameter_protocol(stack) -> None:
    s, gcs = stack()
    gcs.mav.param_request_list_send(1, 1)
    first = gcs.recv("PARAM_VALUE")
    seen = {first.param_index: first.param_id}
    while len(seen) < first.param_count:
        m = gcs.recv("PARAM_VALUE")
        seen[m.param_index] = m.param_id
        assert m.param_type == ml.MAV_PARAM_TYPE_REAL32
    assert set(seen) == set(range(first.param_count))
    assert "ASMC_K2_X" in seen.values() and "SIM_SEED" not in seen.values()  # SITL-only
    # read by index, read by name
    idx = next(i for i, n in seen.items() if n == "ASMC_K2_X")
    gcs.mav.param_request_read_send(1, 1, b"", idx)
    assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_index == idx).param_id == "ASMC_K2_X"
    # set: echoed as stored (REAL32), persisted
    gcs.mav.param_set_send(1, 1, b"ASMC_K2_X", 0.95, ml.MAV_PARAM_TYPE_REAL32)
    v = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "ASMC_K2_X")
    assert v.param_value == struct.unpack("<f", struct.pack("<f", 0.95))[0]
    assert "ASMC_K2_X" in s.param_file.read_text()
    # refused: out of range -> old value and a reason
    gcs.mav.param_set_send(1, 1, b"ASMC_BETA_X", 2.5, ml.MAV_PARAM_TYPE_REAL32)
    v = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "ASMC_BETA_X")
    assert v.param_value == 1.5
    assert "out of range" in gcs.wait_text("ASMC_BETA_X")
    # unknown names of 16 characters, and NaN
    gcs.mav.param_set_send(1, 1, b"ABCDEFGHIJKLMNOP", 1.0, ml.MAV_PARAM_TYPE_REAL32)
    gcs.wait_text("unknown parameter 'ABCDEFGHIJKLMNOP'")
    gcs.mav.param_set_send(1, 1, b"ASMC_K2_Y", math.nan, ml.MAV_PARAM_TYPE_REAL32)
    gcs.wait_text("not a finite number")


def test_parameters_survive_a_restart_after_preflight_storage(stack) -> None:
    s, gcs = stack(sitl=False)
    gcs.mav.param_set_send(1, 1, b"REF_VMAX", 0.3, ml.MAV_PARAM_TYPE_REAL32)
    gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "REF_VMAX")
    assert gcs.command(ml.MAV_CMD_PREFLIGHT_STORAGE, 1).result == ml.MAV_RESULT_ACCEPTED
    s.ap.stop()  # type: ignore[union-attr]
    s.start_autopilot()
    gcs2 = Gcs(s.port, sysid=254)
    try:
        gcs2.connect()
        gcs2.mav.param_request_read_send(1, 1, b"REF_VMAX", -1)
        v = gcs2.recv("PARAM_VALUE", cond=lambda m: m.param_id == "REF_VMAX")
        assert v.param_value == pytest.approx(0.3, rel=1e-6)
    finally:
        gcs2.close()


def test_arming_checks_and_force(stack) -> None:
    s, gcs = stack(sitl=False)  # no SITL: no navigation, no ESCs
    ack = gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == ml.MAV_RESULT_DENIED
    assert "navigation not healthy" in gcs.wait_text("Arm:")
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == \
        ml.MAV_RESULT_ACCEPTED
    gcs.wait_text("armed (forced)")
    # forcing skips the checks, not the failsafes (as ArduPilot): with no navigation at all the
    # navigation failsafe disarms at the next health check
    assert "disarming" in gcs.wait_text("Failsafe navigation")
    assert gcs.heartbeat(cond=lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == ml.MAV_RESULT_ACCEPTED
    # modes needing navigation are refused with the reason
    ack = gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, ArduSubGuided, 0)
    assert ack.result == ml.MAV_RESULT_DENIED
    assert "needs a healthy navigation source" in gcs.wait_text("Mode:")


def test_mode_requests_of_both_conventions(stack) -> None:
    s, gcs = stack()

    def mode_after(*params: float) -> tuple[int, int]:
        ack = gcs.command(ml.MAV_CMD_DO_SET_MODE, *params)
        hb = gcs.heartbeat(timeout=3) if ack.result != ml.MAV_RESULT_ACCEPTED else gcs.heartbeat(
            cond=lambda m: True)
        time.sleep(1.1)
        hb = gcs.heartbeat()
        return ack.result, hb.custom_mode

    assert mode_after(1, ArduSubGuided, 0) == (ml.MAV_RESULT_ACCEPTED, ArduSubGuided)
    assert mode_after(1, 4, 3) == (ml.MAV_RESULT_ACCEPTED, ArduSubPoshold)  # PX4 Hold
    assert mode_after(1, 6, 0) == (ml.MAV_RESULT_ACCEPTED, ArduSubGuided)  # PX4 Offboard
    assert mode_after(1, 4, 6) == (ml.MAV_RESULT_ACCEPTED, 9)  # PX4 Land -> SURFACE
    assert mode_after(1, 3, 0)[0] == ml.MAV_RESULT_DENIED  # ArduSub AUTO: no mission
    assert "no mission" in gcs.wait_text("Mode:")
    assert mode_after(1, 4, 9)[0] == ml.MAV_RESULT_DENIED  # no such PX4 sub mode
    # SET_MODE (pymavlink/MAVProxy path, ArduSub number)
    gcs.mav.set_mode_send(1, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ArduSubManual)
    assert gcs.heartbeat(cond=lambda m: m.custom_mode == ArduSubManual)


def test_guided_step_settles_in_the_planned_time(stack) -> None:
    # 1 m in x and 0.5 m deeper. The reference model plans the move (REF_* parameters); at
    # that planned time the vehicle must be within 2 cm of the target (issue bound).
    s, gcs = stack(speedup=4.0)
    gains = config.reference_model_gains(ParamSet())
    start = gcs.recv("LOCAL_POSITION_NED")
    target = np.array([start.x + 1.0, start.y, start.z + 0.5])
    t_plan = planned_settling_time(gains, np.array([1.0, 0, 0.5, 0, 0, 0]), tol=1e-3)
    assert 5 < t_plan < 60
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, ArduSubGuided, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                               *target, 0, 0, 0, 0, 0, 0, 0, 0)
    sent = gcs.recv("LOCAL_POSITION_NED").time_boot_ms * 1e-3
    pos = gcs.recv("LOCAL_POSITION_NED", timeout=t_plan / 4 + 20,
                   cond=lambda m: m.time_boot_ms * 1e-3 >= sent + t_plan)
    err = np.linalg.norm(np.array([pos.x, pos.y, pos.z]) - target)
    assert err < 0.02, err
    tgt = gcs.recv("POSITION_TARGET_LOCAL_NED")
    assert np.allclose([tgt.x, tgt.y, tgt.z], target, atol=2e-3)


def test_streamed_helix_with_feed_forward(stack) -> None:
    # A GCS streams the paper's helix (position, velocity, acceleration, at the vehicle's time)
    # at 25 Hz wall (6 Hz of vehicle time at 4x); the autopilot extrapolates each setpoint to
    # the sample time. Bound: position RMSE after 20 s within 2x the in-process figure for the
    # same reference from the same rest state (uuv-sim: 1.39 mm).
    s, gcs = stack(speedup=4.0)
    p = ParamSet({"CUR_MODEL": 0})
    ref_run = simulate(p, 40.0)
    m_ref = compute_metrics(config.vehicle_model(p), ref_run.t, ref_run.eta, ref_run.eta_d,
                            ref_run.thrust, ref_run.saturated, ref_run.s, ref_run.vc_ned)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, ArduSubGuided, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    t0 = gcs.recv("LOCAL_POSITION_NED").time_boot_ms * 1e-3 + 0.2
    track: list[tuple[float, float, float, float]] = []
    while True:
        m = gcs.recv("LOCAL_POSITION_NED")
        tv = m.time_boot_ms * 1e-3
        track.append((tv - t0, m.x, m.y, m.z))
        if tv - t0 > 40.0:
            break
        th = max(tv - t0 + 0.05, 0.0)
        r = paper_helix(th)
        gcs.mav.set_position_target_local_ned_send(
            int((t0 + th) * 1000), 1, 1, ml.MAV_FRAME_LOCAL_NED, 0b100000000000,
            *r.eta[:3], *r.eta_dot[:3], *r.eta_ddot[:3], 0.0, 0.0)
    arr = np.array(track)
    late = arr[arr[:, 0] >= 20.0]
    ref = np.array([paper_helix(t).eta[:3] for t in late[:, 0]])
    rmse = float(np.sqrt(np.mean(np.sum((late[:, 1:] - ref) ** 2, axis=1))))
    assert rmse <= 2 * m_ref.rmse_pos, (rmse, m_ref.rmse_pos)


def test_parameter_change_acts_on_the_next_control_step(stack) -> None:
    # Holding 1 m deep at rest (s = 0, e_dot = 0): tau = g(eta) of the nominal model, so the
    # vertical pair carries -(W - B) = 9.56 N of tau_z, T5 = T6 = -tau_z / 2 = -4.78 N. Raising
    # MDL_BUOY to 255 N makes the feed-forward -(235.44 - 255) = 19.56 N, T5 = T6 = -9.78 N,
    # from the first control step after the PARAM_SET.
    s, gcs = stack(speedup=4.0)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, ArduSubGuided, 0).result == 0
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
    start = gcs.recv("LOCAL_POSITION_NED")
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, ml.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                               start.x, start.y, 1.0, 0, 0, 0, 0, 0, 0, 0, 0)
    gcs.recv("LOCAL_POSITION_NED", timeout=30, cond=lambda m: abs(m.z - 1.0) < 0.002
             and abs(m.vz) < 0.002 and m.time_boot_ms > start.time_boot_ms + 20000)
    gcs.mav.param_set_send(1, 1, b"MDL_BUOY", 255.0, ml.MAV_PARAM_TYPE_REAL32)
    gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MDL_BUOY")
    time.sleep(0.5)
    s.ap.stop()  # type: ignore[union-attr]
    log = read_csv(s.tmp / "ap.csv")
    t5 = log["T5"]
    jumps = np.flatnonzero(np.abs(np.diff(t5)) > 3.0)
    assert jumps.size >= 1
    k = jumps[-1]
    assert t5[k] == pytest.approx(-4.78, abs=0.3) and t5[k + 1] == pytest.approx(-9.78, abs=0.3)


def test_mavproxy_session(stack, tmp_path: Path) -> None:
    pexpect = pytest.importorskip("pexpect")
    s, gcs = stack(speedup=1.0)
    gcs.close()
    child = pexpect.spawn(str(BIN / "mavproxy.py"), [
        f"--master=udpout:127.0.0.1:{s.port}", "--nowait", "--source-system=250",
        "--default-modules=param,mode,arm,cmdlong,misc"], encoding="utf-8", timeout=40,
        cwd=str(tmp_path))
    try:
        child.expect("MANUAL>")
        child.sendline("param fetch")
        child.expect(r"Received (\d+) parameters")
        assert int(child.match.group(1)) == ParamService_count()
        child.sendline("param set ASMC_K2_Z 0.45")
        time.sleep(1.0)
        child.sendline("param show ASMC_K2_Z")
        child.expect(r"ASMC_K2_Z\s+0\.4499")
        child.sendline("mode GUIDED")
        child.expect("GUIDED>")
        child.sendline("arm throttle")
        child.expect("AP: armed")
        child.sendline("disarm")
        child.expect("AP: disarmed")
    finally:
        child.sendline("exit")
        child.close(force=True)
    assert "ASMC_K2_Z" in s.param_file.read_text()  # persisted by the vehicle


def ParamService_count() -> int:  # noqa: N802

    return sum(1 for d in REGISTRY.values() if not d.sitl_only)


def test_mavsdk_session(stack) -> None:
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.action.action import Action
    from mavsdk.plugins.param.param import Param
    from mavsdk.plugins.telemetry.telemetry import Telemetry

    s, gcs = stack(sitl=False)
    gcs.close()
    api_port = s.api_endpoint()
    s.start_sitl(1.0)
    with mavsdk_autopilot(api_port) as system:
        tel, par, act = Telemetry(system), Param(system), Action(system)
        end = time.monotonic() + 15
        while time.monotonic() < end and not tel.health().is_local_position_ok:
            time.sleep(0.2)
        assert tel.health().is_local_position_ok
        # health comes from SYS_STATUS; the position from GLOBAL_POSITION_INT (5 Hz), which may
        # not have arrived yet: MAVSDK reports NaN until the first one
        pos = tel.position()
        end = time.monotonic() + 5
        while time.monotonic() < end and math.isnan(pos.latitude_deg):
            time.sleep(0.1)
            pos = tel.position()
        assert pos.latitude_deg == pytest.approx(25.6514, abs=1e-5)
        assert abs(tel.attitude_euler().roll_deg) < 1.0
        assert par.get_param_float("ASMC_K2_X") == pytest.approx(0.8, rel=1e-6)
        par.set_param_float("ASMC_K2_X", 0.75)
        assert par.get_param_float("ASMC_K2_X") == pytest.approx(0.75, rel=1e-6)
        act.arm()
        end = time.monotonic() + 5
        while time.monotonic() < end and not tel.armed():
            time.sleep(0.1)
        assert tel.armed()
        act.disarm()
        end = time.monotonic() + 5
        while time.monotonic() < end and tel.armed():
            time.sleep(0.1)
        assert not tel.armed()
