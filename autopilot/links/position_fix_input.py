"""MAVLink position fixes -> the vehicle layer's PositionSample and OdometrySample.

What a companion computer's drivers send (docs/sensors.md): a USBL's fix as ``GPS_INPUT`` or
``GLOBAL_VISION_POSITION_ESTIMATE``, motion capture or VIO as ``ODOMETRY``. The functions take
the pymavlink message objects (any object with the fields) and return a sample or a Rejection
with its reason; the MAVLink link calls them (autopilot/links/mavlink/ wires them).

Time of validity: ``time_usec`` / ``usec`` on the bus' time base (the driver's timestamp of the
measurement; in SITL, simulation time as the IMU's).

* GPS_INPUT: lat/lon (degE7) and ``alt`` (m MSL) -> local NED from the origin (NAV_ORIGIN_*);
  variances from ``horiz_accuracy`` / ``vert_accuracy`` (m, 1 sigma), or ``default_sd`` where
  the driver flags them ignored or gives 0. Rejected: ``fix_type`` below 3 (no 3-D fix), the
  altitude ignored (a 2-D fix), lat/lon out of range, non-finite values, a fix farther than
  ``max_range`` from the origin.
* GLOBAL_VISION_POSITION_ESTIMATE: local NED x, y, z (m); variances from the covariance's
  upper triangle (elements 0, 6, 11), ``default_sd`` when its first element is NaN (unknown).
* ODOMETRY: frame ``MAV_FRAME_LOCAL_NED`` only (others rejected: their origin or heading is not
  ours); the child frame ``MAV_FRAME_BODY_FRD`` (velocity in the body, as the estimator takes
  it) or ``MAV_FRAME_LOCAL_NED`` (velocity in NED, rotated into the body here). The quaternion
  (w, x, y, z) must be finite with a norm within 10 % of 1 (normalised here). A velocity of NaN
  means unknown: vel_body and vel_cov NaN (fuse the pose only). Covariances: the upper
  triangles to symmetric 6x6 (pose) and 3x3 (the linear velocity block); NaN first element =
  unknown = NaN matrices.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from autopilot.core.geodesy import Origin, ned_from_geodetic
from autopilot.core.model import Vec
from autopilot.vehicle.sensor_input import OdometrySample, PositionSample, Rejection

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_BODY_FRD = 12
IGNORE_ALT = 1
IGNORE_HORIZ_ACC = 64
IGNORE_VERT_ACC = 128


def covariance_from_upper(upper: Any, n: int = 6) -> Vec:
    """MAVLink's upper-right triangle (row-major, 21 for 6x6) -> a symmetric matrix; NaN
    everywhere when the first element is NaN (MAVLink's "unknown")."""
    u = [float(x) for x in upper]
    if not u or math.isnan(u[0]):
        return np.full((n, n), math.nan)
    m = np.empty((n, n))
    k = 0
    for i in range(n):
        for j in range(i, n):
            m[i, j] = m[j, i] = u[k]
            k += 1
    return m


def from_gps_input(m: Any, origin: Origin, default_sd: float = 1.0,
                   max_range: float = 1e5) -> PositionSample | Rejection:
    if m.fix_type < 3:
        return Rejection("usbl", f"GPS_INPUT fix_type {m.fix_type} (no 3-D fix)")
    if m.ignore_flags & IGNORE_ALT:
        return Rejection("usbl", "GPS_INPUT altitude ignored (a 2-D fix)")
    lat, lon, alt = m.lat * 1e-7, m.lon * 1e-7, float(m.alt)
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0 and math.isfinite(alt)):
        return Rejection("usbl", "GPS_INPUT latitude, longitude or altitude out of range")
    ned = np.array(ned_from_geodetic(origin, math.radians(lat), math.radians(lon), alt))
    if float(np.linalg.norm(ned)) > max_range:
        return Rejection("usbl", f"GPS_INPUT fix farther than {max_range:g} m from the origin")
    h = float(m.horiz_accuracy)
    v = float(m.vert_accuracy)
    if m.ignore_flags & IGNORE_HORIZ_ACC or not (math.isfinite(h) and h > 0):
        h = default_sd
    if m.ignore_flags & IGNORE_VERT_ACC or not (math.isfinite(v) and v > 0):
        v = default_sd
    return PositionSample(m.time_usec * 1e-6, ned, np.diag([h * h, h * h, v * v]))


def from_vision_position(m: Any, default_sd: float = 1.0, max_range: float = 1e5
                         ) -> PositionSample | Rejection:
    ned = np.array([m.x, m.y, m.z], dtype=float)
    if not np.all(np.isfinite(ned)):
        return Rejection("usbl", "GLOBAL_VISION_POSITION_ESTIMATE with a non-finite position")
    if float(np.linalg.norm(ned)) > max_range:
        return Rejection("usbl", f"vision position farther than {max_range:g} m from the origin")
    c = covariance_from_upper(m.covariance)
    var = np.diag(c)[:3]
    if not (np.all(np.isfinite(var)) and np.all(var > 0)):
        var = np.full(3, default_sd**2)
    return PositionSample(m.usec * 1e-6, ned, np.diag(var))


def from_odometry(m: Any) -> OdometrySample | Rejection:
    if m.frame_id != MAV_FRAME_LOCAL_NED:
        return Rejection("odometry", f"ODOMETRY frame_id {m.frame_id} (only MAV_FRAME_LOCAL_NED)")
    if m.child_frame_id not in (MAV_FRAME_BODY_FRD, MAV_FRAME_LOCAL_NED):
        return Rejection("odometry", f"ODOMETRY child_frame_id {m.child_frame_id} (only "
                         "MAV_FRAME_BODY_FRD or MAV_FRAME_LOCAL_NED)")
    pos = np.array([m.x, m.y, m.z], dtype=float)
    q = np.array(m.q, dtype=float)
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q))):
        return Rejection("odometry", "ODOMETRY with a non-finite position or attitude")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 0.1:
        return Rejection("odometry", f"ODOMETRY quaternion norm {norm:g} (not a rotation)")
    q = q / norm
    vel = np.array([m.vx, m.vy, m.vz], dtype=float)
    pose_cov = covariance_from_upper(m.pose_covariance)
    vel_cov = covariance_from_upper(m.velocity_covariance)[:3, :3]
    if not np.all(np.isfinite(vel)):
        vel = np.full(3, math.nan)
        vel_cov = np.full((3, 3), math.nan)
    elif float(np.linalg.norm(vel)) > 20.0:
        return Rejection("odometry", "ODOMETRY speed beyond 20 m/s")
    elif m.child_frame_id == MAV_FRAME_LOCAL_NED:
        R = _rotation_wxyz(q)  # body -> NED
        vel = R.T @ vel
        if np.all(np.isfinite(vel_cov)):
            vel_cov = R.T @ vel_cov @ R
    return OdometrySample(m.time_usec * 1e-6, pos, q, vel, pose_cov, vel_cov)


def _rotation_wxyz(q: Vec) -> Vec:
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


DEFAULT_SD = 1.0  # m, a fix's 1-sigma accuracy where its driver gives none
FIX_MESSAGES = ("GPS_INPUT", "GLOBAL_VISION_POSITION_ESTIMATE", "ODOMETRY")


def unpack(m: Any, origin: Origin, max_range: float
           ) -> PositionSample | OdometrySample | Rejection | None:
    """One of FIX_MESSAGES as the estimator takes it (None for any other message): what the
    MAVLink server gives the vehicle, and ``uuv-sim`` its in-process estimator."""
    kind = m.get_type()
    if kind == "GPS_INPUT":
        return from_gps_input(m, origin, DEFAULT_SD, max_range)
    if kind == "GLOBAL_VISION_POSITION_ESTIMATE":
        return from_vision_position(m, DEFAULT_SD, max_range)
    if kind == "ODOMETRY":
        return from_odometry(m)
    return None
