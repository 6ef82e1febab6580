"""Telemetry: the streams a ground station reads, built from the vehicle's status snapshot
(``vehicle/status.py``), their rates (defaults, SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), and
the messages sent on request (HEARTBEAT, AUTOPILOT_VERSION, HOME_POSITION, GPS_GLOBAL_ORIGIN).

Time fields (``time_boot_ms``, ``time_usec``) carry the vehicle's time: the navigation
timestamp, i.e. simulation time in SITL; before the first sample, the time since start.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core.attitude import quaternion_from_euler
from autopilot.core.geodesy import Origin, geodetic_from_ned
from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.links.mavlink.rc_input import RcInput
from autopilot.links.mavlink.standard_modes import current_mode
from autopilot.vehicle.modes import CLOSED_LOOP, Mode
from autopilot.vehicle.status import VehicleStatus

VERSION = (0, 1, 0)
CAPABILITIES = (m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | m.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | m.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | m.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | m.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | m.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
SENSORS = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | m.MAV_SYS_STATUS_SENSOR_3D_MAG | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | m.MAV_SYS_STATUS_SENSOR_GPS | m.MAV_SYS_STATUS_SENSOR_VISION_POSITION
           | m.MAV_SYS_STATUS_AHRS | m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
NAV_SENSORS = SENSORS & ~m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
# the onboard estimator's sensors (nav_health.nav_status) as SYS_STATUS bits: the DVL and
# odometry as ArduSub reports a DVL or a VIO (visual odometry), the USBL's fixes as GPS_INPUT
ESTIMATOR_SENSOR_BITS = {
    "imu": m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "mag": m.MAV_SYS_STATUS_SENSOR_3D_MAG, "depth": m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    "dvl": m.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
    "odometry": m.MAV_SYS_STATUS_SENSOR_VISION_POSITION, "position": m.MAV_SYS_STATUS_SENSOR_GPS}
# EKF_STATUS_FLAGS bits that mean something else in ESTIMATOR_STATUS_FLAGS (1024: uninitialised
# there, GPS glitch here)
NOT_ESTIMATOR_FLAGS = m.EKF_UNINITIALIZED
WATER_DENSITY = 1000.0  # kg/m^3, depth -> pressure (fresh water, the SITL's default)
G = 9.80665
MANUAL_INPUT_MODES = (Mode.MANUAL, Mode.STABILIZE, Mode.ACRO, Mode.ALT_HOLD)

# default stream intervals (s); 0 = off. Changeable with SET_MESSAGE_INTERVAL.
DEFAULT_RATES_HZ = {
    "SYS_STATUS": 1, "SYSTEM_TIME": 1, "ATTITUDE": 10, "ATTITUDE_QUATERNION": 10,
    "LOCAL_POSITION_NED": 10, "GLOBAL_POSITION_INT": 5, "BATTERY_STATUS": 1,
    "SCALED_PRESSURE": 2, "VFR_HUD": 4, "SERVO_OUTPUT_RAW": 4, "ACTUATOR_OUTPUT_STATUS": 4,
    "ESC_TELEMETRY_1_TO_4": 2, "POSITION_TARGET_LOCAL_NED": 4, "NAMED_VALUE_FLOAT": 2,
    "EXTENDED_SYS_STATE": 1, "HOME_POSITION": 0.2, "GPS_GLOBAL_ORIGIN": 0.1,
    "CURRENT_MODE": 0.5,  # and at every mode change (standard modes)
    "SCALED_PRESSURE2": 2, "NAV_CONTROLLER_OUTPUT": 2, "RC_CHANNELS": 2, "RELAY_STATUS": 1,
    "EKF_STATUS_REPORT": 2,  # with the onboard estimator (NAV_SOURCE 1, 2)
    "ESTIMATOR_STATUS": 2,  # the same, as PX4 sends it, with the position accuracy
    "ATTITUDE_TARGET": 4,  # the reference attitude and body rates, as PX4 sends it
}
# legacy REQUEST_DATA_STREAM groups (ArduPilot's assignment)
DATA_STREAMS = {
    m.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "POSITION_TARGET_LOCAL_NED",
                                        "BATTERY_STATUS", "SYSTEM_TIME",
                                        "NAV_CONTROLLER_OUTPUT", "EKF_STATUS_REPORT",
                                        "ESTIMATOR_STATUS"),
    m.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    m.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "ATTITUDE_QUATERNION", "ATTITUDE_TARGET"),
    m.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    m.MAV_DATA_STREAM_EXTRA3: ("SCALED_PRESSURE", "SCALED_PRESSURE2", "ESC_TELEMETRY_1_TO_4",
                               "EXTENDED_SYS_STATE", "NAMED_VALUE_FLOAT"),
    m.MAV_DATA_STREAM_RAW_CONTROLLER: ("SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS"),
    m.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW", "RC_CHANNELS", "RELAY_STATUS"),
}
AXES = ("x", "y", "z", "phi", "theta", "psi")
MIN_INTERVAL = 0.005  # s: no stream faster than 200 Hz, whatever is asked


class Telemetry:
    def __init__(self, esc_status: Callable[[], dict[int, Any]], thrust_max: Callable[[], float],
                 rc: RcInput, say: Callable[[str], None] = print) -> None:
        self.esc_status = esc_status
        self.thrust_max = thrust_max
        self.rc = rc
        self.say = say
        self.boot = time.monotonic()
        self.intervals = {k: (1.0 / v if v else 0.0) for k, v in DEFAULT_RATES_HZ.items()}
        self._due: dict[str, float] = {k: 0.0 for k in self.intervals}
        self._build_errors: set[str] = set()
        self._mode_sent: Mode | None = None  # for CURRENT_MODE at every change

    # -- time -------------------------------------------------------------------------------
    def vehicle_time(self, st: VehicleStatus | None = None, t: float | None = None) -> float:
        """The snapshot's time (or ``t``, the latest navigation sample's); before any, the
        time since start."""
        t = st.t if st is not None else t
        return t if t is not None else time.monotonic() - self.boot

    def time_boot_ms(self, st: VehicleStatus) -> int:
        return int(self.vehicle_time(st) * 1000) & 0xFFFFFFFF

    # -- rates ------------------------------------------------------------------------------
    def due(self, wall: float, mode: Mode) -> list[str]:
        """The streams due at ``wall`` (CURRENT_MODE at once on a mode change), their next
        times set; cheap, so the snapshot is built only when something is to be sent."""
        if mode != self._mode_sent:
            self._mode_sent = mode
            self._due["CURRENT_MODE"] = 0.0
        names = [n for n, iv in self.intervals.items() if iv > 0 and wall >= self._due[n]]
        for name in names:
            self._due[name] = wall + self.intervals[name]
        return names

    def messages(self, names: list[str], st: VehicleStatus, intended: Mode | None
                 ) -> list[Any]:
        """The messages of the streams ``names`` from the snapshot ``st``."""
        out: list[Any] = []
        for name in names:
            try:
                out += self.build(name, st, intended)
            except (ValueError, OverflowError, struct.error) as exc:
                if name not in self._build_errors:
                    self._build_errors.add(name)
                    self.say(f"telemetry {name} not sent: {exc}")
        return out

    def set_interval(self, msg_id: int, interval_us: float) -> tuple[int, str | None]:
        """SET_MESSAGE_INTERVAL: -1 off, 0 (or NaN) the default, else the interval in us."""
        name = m.mavlink_map[msg_id].msgname if msg_id in m.mavlink_map else None
        if name not in self.intervals:
            return m.MAV_RESULT_UNSUPPORTED, None
        if interval_us == -1:
            self.intervals[name] = 0.0
        elif interval_us == 0 or interval_us != interval_us:
            rate = DEFAULT_RATES_HZ[name]
            self.intervals[name] = 1.0 / rate if rate else 0.0
        elif interval_us > 0:
            self.intervals[name] = max(interval_us * 1e-6, MIN_INTERVAL)
        else:
            return m.MAV_RESULT_DENIED, f"Interval: {interval_us} us is not valid"
        self._due[name] = 0.0
        return m.MAV_RESULT_ACCEPTED, None

    def request_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> None:
        groups = DATA_STREAMS.values() if stream_id == m.MAV_DATA_STREAM_ALL \
            else [DATA_STREAMS.get(stream_id, ())]
        for group in groups:
            for name in group:
                if not start or rate_hz == 0:
                    self.intervals[name] = 0.0
                else:
                    self.intervals[name] = 1.0 / min(rate_hz, 50)
                self._due[name] = 0.0

    # -- messages ---------------------------------------------------------------------------
    def heartbeat(self, st: VehicleStatus) -> Any:
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if st.armed:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        if st.mode in CLOSED_LOOP:
            base |= m.MAV_MODE_FLAG_STABILIZE_ENABLED
        if st.mode == Mode.GUIDED:
            base |= m.MAV_MODE_FLAG_GUIDED_ENABLED
        if st.mode in MANUAL_INPUT_MODES:
            base |= m.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if st.armed:
            status = m.MAV_STATE_ACTIVE if st.nav_ok and st.escs_ok else m.MAV_STATE_CRITICAL
        else:
            status = m.MAV_STATE_STANDBY if st.nav_ok else m.MAV_STATE_UNINIT
        return m.MAVLink_heartbeat_message(m.MAV_TYPE_SUBMARINE, m.MAV_AUTOPILOT_GENERIC, base,
                                           int(st.mode), status, 3)

    @staticmethod
    def autopilot_version(sysid: int) -> Any:
        ver = (VERSION[0] << 24) | (VERSION[1] << 16) | (VERSION[2] << 8) | 255
        return m.MAVLink_autopilot_version_message(
            CAPABILITIES, ver, ver, 0, 0, bytes(8), bytes(8), bytes(8), 0, 0, sysid, bytes(18))

    @staticmethod
    def _global(origin: Origin, x: float, y: float, z: float) -> tuple[int, int, int]:
        lat, lon, h = geodetic_from_ned(origin, x, y, z)
        return (int(round(math.degrees(lat) * 1e7)), int(round(math.degrees(lon) * 1e7)),
                int(round(h * 1000)))

    def home_position(self, st: VehicleStatus) -> Any:
        hx, hy, hz = st.home_ned
        lat, lon, alt = self._global(st.origin, hx, hy, hz)
        return m.MAVLink_home_position_message(lat, lon, alt, hx, hy, hz, [1.0, 0, 0, 0],
                                               0, 0, 0, int(self.vehicle_time(st) * 1e6))

    def gps_global_origin(self, st: VehicleStatus) -> Any:
        lat, lon, alt = self._global(st.origin, 0.0, 0.0, 0.0)
        return m.MAVLink_gps_global_origin_message(lat, lon, alt,
                                                   int(self.vehicle_time(st) * 1e6))

    @staticmethod
    def nav_controller_output(st: VehicleStatus) -> Any:
        """What the controller is steering to: the reference's roll, pitch and heading (deg),
        bearing and horizontal distance to the held or GUIDED target (AUTO: to the reference,
        which leads the vehicle along the leg), altitude error (m: the reference's altitude
        minus the vehicle's, as ArduPilot; + = the vehicle is deeper than its reference)."""
        ref, eta = st.ref, st.eta
        if ref is None or eta is None:
            return m.MAVLink_nav_controller_output_message(0, 0, 0, 0, 0, 0, 0, 0)
        dx, dy = st.goal[0] - eta[0], st.goal[1] - eta[1]
        dist = math.hypot(dx, dy)
        bearing = math.degrees(math.atan2(dy, dx)) if dist > 1e-3 else math.degrees(eta[5])
        return m.MAVLink_nav_controller_output_message(
            math.degrees(ref.eta[3]), math.degrees(ref.eta[4]),
            int(round(math.degrees(ref.eta[5]))) % 360, int(round(bearing)) % 360,
            min(int(round(dist)), 65535), float(eta[2] - ref.eta[2]), 0.0, 0.0)

    @staticmethod
    def sensor_bits(st: VehicleStatus) -> tuple[int, int]:
        """SYS_STATUS (present = enabled, healthy). The INS solution: every navigation sensor
        healthy while its solution is fresh. The onboard estimator: each sensor it uses,
        healthy while its measurements are being fused, and the AHRS while the attitude,
        heading and depth are converged."""
        n = st.nav
        if n is None:
            present, health = SENSORS, NAV_SENSORS if st.nav_ok else 0
        else:
            present = m.MAV_SYS_STATUS_AHRS | m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            health = m.MAV_SYS_STATUS_AHRS if n.attitude_ok and st.nav_ok else 0
            good = bad = 0  # a bit two sensors share (the DVL's, odometry's) needs both
            for kind, ok in n.sensors:
                present |= ESTIMATOR_SENSOR_BITS[kind]
                if ok:
                    good |= ESTIMATOR_SENSOR_BITS[kind]
                else:
                    bad |= ESTIMATOR_SENSOR_BITS[kind]
            health |= good & ~bad
        if st.escs_ok:
            health |= m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        return present, health

    def battery(self) -> tuple[int, int]:
        st = self.esc_status()
        if not st:
            return 65535, -1
        volt = int(round(1000 * max(e.voltage for e in st.values())))
        amps = int(round(100 * sum(e.current for e in st.values())))
        return volt, amps

    def build(self, name: str, st: VehicleStatus, intended: Mode | None = None) -> list[Any]:
        """The stream ``name``'s messages now (empty when there is nothing to say)."""
        tb = self.time_boot_ms(st)
        if name == "SYS_STATUS":
            present, health = self.sensor_bits(st)
            if st.prearm_ok:
                health |= m.MAV_SYS_STATUS_PREARM_CHECK
                present |= m.MAV_SYS_STATUS_PREARM_CHECK
            volt, amps = self.battery()
            return [m.MAVLink_sys_status_message(present, present, health, 0, volt, amps, -1,
                                                 0, 0, 0, 0, 0, 0)]
        if name == "EKF_STATUS_REPORT":  # QGC's and MAVProxy's EKF display
            if (n := st.nav) is None:
                return []
            return [m.MAVLink_ekf_status_report_message(
                n.flags, n.velocity_ratio, n.pos_horiz_ratio, n.pos_vert_ratio, n.compass_ratio,
                0.0, 0.0)]
        if name == "ESTIMATOR_STATUS":
            if (n := st.nav) is None:
                return []
            h_sd, v_sd = (0.0, 0.0) if math.isnan(n.pos_horiz_sd) else \
                (n.pos_horiz_sd, n.pos_vert_sd)
            return [m.MAVLink_estimator_status_message(
                int(self.vehicle_time(st) * 1e6), n.flags & ~NOT_ESTIMATOR_FLAGS,
                n.velocity_ratio, n.pos_horiz_ratio, n.pos_vert_ratio, n.compass_ratio, 0.0, 0.0,
                h_sd, v_sd)]
        if name == "RC_CHANNELS":
            return [m.MAVLink_rc_channels_message(tb, len(self.rc.channels), *self.rc.report(),
                                                  255)]
        if name == "CURRENT_MODE":
            return [current_mode(st.mode, intended)]
        if name == "SYSTEM_TIME":
            return [m.MAVLink_system_time_message(0, tb)]
        if name == "HOME_POSITION":
            return [self.home_position(st)]
        if name == "GPS_GLOBAL_ORIGIN":
            return [self.gps_global_origin(st)]
        if name == "EXTENDED_SYS_STATE":
            landed = m.MAV_LANDED_STATE_IN_AIR if st.armed else m.MAV_LANDED_STATE_ON_GROUND
            return [m.MAVLink_extended_sys_state_message(m.MAV_VTOL_STATE_UNDEFINED, landed)]
        if name == "BATTERY_STATUS":
            volt, amps = self.battery()
            cells = [volt] + [65535] * 9
            return [m.MAVLink_battery_status_message(0, m.MAV_BATTERY_FUNCTION_ALL,
                                                     m.MAV_BATTERY_TYPE_LION, 32767, cells,
                                                     amps, -1, -1, -1)]
        tmax = self.thrust_max()
        usec = int(self.vehicle_time(st) * 1e6)
        if name == "SERVO_OUTPUT_RAW":  # 1-6 the thrusters, 7-16 the accessories
            pwm = [int(round(1500 + 400 * max(-1.0, min(1.0, t / tmax)))) for t in st.thrust]
            return [m.MAVLink_servo_output_raw_message(usec & 0xFFFFFFFF, 0, *pwm, *st.outputs)]
        if name == "RELAY_STATUS":
            present = sum(1 << i for i, r in enumerate(st.relays) if r is not None)
            on = sum(1 << i for i, r in enumerate(st.relays) if r)
            return [m.MAVLink_relay_status_message(tb, on, present)]
        if name == "ACTUATOR_OUTPUT_STATUS":
            act = [float(t / tmax) for t in st.thrust] + [0.0] * 26
            return [m.MAVLink_actuator_output_status_message(usec, 6, act)]
        if name == "ESC_TELEMETRY_1_TO_4":  # and 5_TO_8, from the CAN esc.Status
            esc = self.esc_status()
            msgs = []
            for base, cls in ((0, m.MAVLink_esc_telemetry_1_to_4_message),
                              (4, m.MAVLink_esc_telemetry_5_to_8_message)):
                es = [esc.get(i) for i in range(base, base + 4)]
                msgs.append(cls(
                    [int(e.temperature - 273.15) if e else 0 for e in es],
                    [int(round(e.voltage * 100)) if e else 0 for e in es],
                    [int(round(e.current * 100)) if e else 0 for e in es],
                    [0] * 4,
                    [abs(int(e.rpm)) if e else 0 for e in es],
                    [1 if e else 0 for e in es]))
            return msgs
        if name == "NAMED_VALUE_FLOAT":
            msgs = [m.MAVLink_named_value_float_message(tb, key.encode(), float(val))
                    for key, val in st.pilot]
            if st.K1 is None or st.s is None:
                return msgs
            for i, ax in enumerate(AXES):
                for label, values in (("K1", st.K1), ("s", st.s)):
                    if math.isfinite(values[i]):
                        msgs.append(m.MAVLink_named_value_float_message(
                            tb, f"{label}_{ax}"[:10].encode(), float(values[i])))
            return msgs
        if st.eta is None or st.nu is None:
            return []
        eta, nu = np.array(st.eta), np.array(st.nu)
        if name == "ATTITUDE":
            return [m.MAVLink_attitude_message(tb, *map(float, eta[3:]), *map(float, nu[3:]))]
        if name == "ATTITUDE_QUATERNION":
            x, y, z, w = quaternion_from_euler(*eta[3:])
            return [m.MAVLink_attitude_quaternion_message(tb, w, x, y, z, *map(float, nu[3:]),
                                                          [0.0] * 4)]
        v_ned = dyn.R_matrix(eta) @ nu[:3]
        if name == "LOCAL_POSITION_NED":
            return [m.MAVLink_local_position_ned_message(tb, *map(float, eta[:3]),
                                                         *map(float, v_ned))]
        if name == "GLOBAL_POSITION_INT":
            lat, lon, alt = self._global(st.origin, *eta[:3])
            hdg = int(round(math.degrees(eta[5]) * 100)) % 36000
            return [m.MAVLink_global_position_int_message(
                tb, lat, lon, alt, int(round(-eta[2] * 1000)),
                *(int(round(c * 100)) for c in v_ned), hdg)]
        if name in ("SCALED_PRESSURE", "SCALED_PRESSURE2"):
            # the water column above the vehicle (hPa); SCALED_PRESSURE2 is where ArduSub
            # reports its external depth sensor, and where BlueOS and QGC read the depth
            press = 1013.25 + WATER_DENSITY * G * max(eta[2], 0.0) / 100.0
            cls = m.MAVLink_scaled_pressure_message if name == "SCALED_PRESSURE" else \
                m.MAVLink_scaled_pressure2_message
            return [cls(tb, press, 0.0, 1500, 0)]
        if name == "VFR_HUD":
            speed = float(math.hypot(v_ned[0], v_ned[1]))
            throttle = int(round(100 * max(abs(t) for t in st.thrust) / tmax))
            return [m.MAVLink_vfr_hud_message(speed, speed, int(math.degrees(eta[5])) % 360,
                                              throttle, float(-eta[2]), float(-v_ned[2]))]
        ref = st.ref
        if name == "POSITION_TARGET_LOCAL_NED":
            if ref is None:
                return []
            return [m.MAVLink_position_target_local_ned_message(
                tb, m.MAV_FRAME_LOCAL_NED, 0, *map(float, ref.eta[:3]),
                *map(float, ref.eta_dot[:3]), *map(float, ref.eta_ddot[:3]),
                float(ref.eta[5]), float(ref.eta_dot[5]))]
        if name == "ATTITUDE_TARGET":  # the attitude the controller tracks, tilt included
            if ref is None:
                return []
            x, y, z, w = quaternion_from_euler(*map(float, ref.eta[3:]))
            rates = dyn.J_inv_mul(dyn.trig(ref.eta), ref.eta_dot)[3:]  # T^-1 eta_2_dot
            load = float(np.mean(np.abs(st.thrust))) / max(self.thrust_max(), 1e-9)
            return [m.MAVLink_attitude_target_message(tb, 0, [w, x, y, z], *map(float, rates),
                                                      min(load, 1.0))]
        if name == "NAV_CONTROLLER_OUTPUT":
            return [self.nav_controller_output(st)]
        return []
