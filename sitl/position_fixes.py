"""Position fixes the way a companion computer's drivers give them to the autopilot: MAVLink
over UDP to the autopilot's port (``uuv-sitl --fixes-to udpout:HOST:PORT``), system ID
SYSID_THISMAV (the vehicle's own), as a driver on the vehicle does.

* USBL (USBL_ENABLE 1 or 2): a fix of the true position + N(0, USBL_NOISE^2) per axis, every
  1 / USBL_RATE s, sent USBL_DELAY after its time of validity (the acoustic round trip and the
  topside processing), as ``GPS_INPUT`` (component 220, MAV_COMP_ID_GPS: lat/lon in degE7 and
  the height MSL from NAV_ORIGIN_*, horiz/vert accuracy = USBL_NOISE, velocities ignored,
  fix_type 3) or ``GLOBAL_VISION_POSITION_ESTIMATE`` (component 197: local NED x, y, z; no
  attitude, so roll, pitch, yaw and their variances are NaN; position variances USBL_NOISE^2).
  ``time_usec``/``usec`` is the fix's time of validity on the bus' time base (SITL: simulation
  time, as the IMU's timestamps).
* motion capture (NAV_SOURCE 2 or MOCAP_ENABLE 1): ``ODOMETRY`` at MOCAP_RATE (component 197,
  frame MAV_FRAME_LOCAL_NED, child MAV_FRAME_BODY_FRD, estimator MAV_ESTIMATOR_TYPE_MOCAP):
  the true pose + N(0, MOCAP_POS_SD^2) per axis and an attitude error of N(0, MOCAP_ATT_SD^2)
  per Euler angle, the body velocity + N(0, 2 MOCAP_POS_SD^2 MOCAP_RATE^2) per axis and the
  body rates + N(0, 2 MOCAP_ATT_SD^2 MOCAP_RATE^2) (what differencing two noisy poses gives:
  0.07 m/s and 0.14 rad/s at the defaults); sent MOCAP_DELAY after validity.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.core.attitude import quaternion_from_euler
from autopilot.core.geodesy import geodetic_from_ned
from autopilot.vehicle.param_registry import ParamSet
from sitl.nav_source import origin_from_params
from sitl.truth import Motion, Schedule, seeded_rng

GPS_INPUT, VISION = 1, 2
IGNORE_VELOCITY = (mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT
                   | mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
                   | mavlink.GPS_INPUT_IGNORE_FLAG_HDOP | mavlink.GPS_INPUT_IGNORE_FLAG_VDOP)


def udp_target(spec: str) -> tuple[str, int]:
    """``udpout:HOST:PORT`` (or ``HOST:PORT``) -> (host, port); ValueError with the reason."""
    rest = spec.removeprefix("udpout:")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--fixes-to expects udpout:HOST:PORT, got {spec!r}")
    return host.strip("[]"), int(port)


def upper_triangle(diag: list[float]) -> list[float]:
    """MAVLink's 21-element upper-right triangle of a 6x6 covariance with this diagonal."""
    out = []
    for i in range(6):
        for j in range(i, 6):
            out.append(diag[i] if i == j else 0.0)
    return out


class UdpSender:
    """The fixes' transport on a vehicle (and in ``uuv-sitl``): datagrams to the autopilot's
    MAVLink port."""

    def __init__(self, target: tuple[str, int]) -> None:
        family = socket.AF_INET6 if ":" in target[0] else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.target = target

    def __call__(self, data: bytes) -> None:
        self.sock.sendto(data, self.target)

    def close(self) -> None:
        self.sock.close()


class PositionFixes:
    """``send`` takes one encoded MAVLink message (OSError when it cannot go): a
    ``UdpSender``, or in process (``uuv-sim``, sitl/onboard_nav.py) the autopilot's parser."""

    def __init__(self, params: ParamSet, send: Callable[[bytes], None]) -> None:
        self.usbl_kind = int(params["USBL_ENABLE"])
        self.mocap_on = int(params["NAV_SOURCE"]) == 2 or int(params["MOCAP_ENABLE"]) == 1
        self.origin = origin_from_params(params)
        self.usbl_sd, self.usbl_delay = params["USBL_NOISE"], params["USBL_DELAY"]
        self.mocap_sd, self.att_sd = params["MOCAP_POS_SD"], params["MOCAP_ATT_SD"]
        self.mocap_delay = params["MOCAP_DELAY"]
        self.vel_sd = math.sqrt(2.0) * self.mocap_sd * params["MOCAP_RATE"]
        self.rate_sd = math.sqrt(2.0) * self.att_sd * params["MOCAP_RATE"]
        self._usbl_at = Schedule(params["USBL_RATE"])
        self._mocap_at = Schedule(params["MOCAP_RATE"])
        self.rng = seeded_rng(params["DVL_SEED"], params["SIM_SEED"], 5)
        sysid = int(params["SYSID_THISMAV"])
        self.gps = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=mavlink.MAV_COMP_ID_GPS)
        self.vio = mavlink.MAVLink(None, srcSystem=sysid,
                                   srcComponent=mavlink.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY)
        self.send = send
        self.pending: list[tuple[float, str, bytes]] = []
        self.sent = {"usbl": 0, "odometry": 0}
        self.send_errors = 0

    @property
    def active(self) -> bool:
        return self.usbl_kind != 0 or self.mocap_on

    def sample(self, t1: float, at: Callable[[float], Motion]) -> None:
        """Take the fixes due in the step ending at t1 (``at(t)``: the motion at t)."""
        if self.usbl_kind:
            for t in self._usbl_at.due(t1):
                self.pending.append((t + self.usbl_delay, "usbl", self._usbl(at(t))))
        if self.mocap_on:
            for t in self._mocap_at.due(t1):
                self.pending.append((t + self.mocap_delay, "odometry", self._odometry(at(t))))
        self.pending.sort(key=lambda x: x[0])

    def send_due(self, t: float) -> None:
        while self.pending and self.pending[0][0] <= t + 1e-9:
            _, kind, data = self.pending.pop(0)
            try:
                self.send(data)
                self.sent[kind] += 1
            except OSError:
                self.send_errors += 1

    def _usbl(self, m: Motion) -> bytes:
        x, y, z = (m.eta[:3] + self.usbl_sd * self.rng.standard_normal(3)).tolist()
        t_us = int(round(m.t * 1e6))
        if self.usbl_kind == GPS_INPUT:
            lat, lon, h = geodetic_from_ned(self.origin, x, y, z)
            msg = self.gps.gps_input_encode(
                t_us, 0, IGNORE_VELOCITY, 0, 0, 3, int(round(math.degrees(lat) * 1e7)),
                int(round(math.degrees(lon) * 1e7)), h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                self.usbl_sd, self.usbl_sd, 0)
            return bytes(msg.pack(self.gps))
        var = self.usbl_sd**2
        nan = math.nan
        msg = self.vio.global_vision_position_estimate_encode(
            t_us, x, y, z, nan, nan, nan, upper_triangle([var, var, var, nan, nan, nan]))
        return bytes(msg.pack(self.vio))

    def _odometry(self, m: Motion) -> bytes:
        n = self.rng.standard_normal(12)
        pos = m.eta[:3] + self.mocap_sd * n[:3]
        att = m.eta[3:] + self.att_sd * n[3:6]
        vel = m.nu[:3] + self.vel_sd * n[6:9]
        rate = m.nu[3:] + self.rate_sd * n[9:]
        qx, qy, qz, qw = quaternion_from_euler(float(att[0]), float(att[1]), float(att[2]))
        pv, av, vv, rv = self.mocap_sd**2, self.att_sd**2, self.vel_sd**2, self.rate_sd**2
        msg = self.vio.odometry_encode(
            int(round(m.t * 1e6)), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            float(pos[0]), float(pos[1]), float(pos[2]), [qw, qx, qy, qz],
            float(vel[0]), float(vel[1]), float(vel[2]),
            float(rate[0]), float(rate[1]), float(rate[2]),
            upper_triangle([pv, pv, pv, av, av, av]),
            upper_triangle([vv, vv, vv, rv, rv, rv]),
            0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100)
        return bytes(msg.pack(self.vio))

    def summary(self) -> str:
        return (f"USBL fixes {self.sent['usbl']}, ODOMETRY {self.sent['odometry']}, send errors "
                f"{self.send_errors}")

