"""MAVLink position fixes -> samples (autopilot/links/position_fix_input.py), round trip
through the SITL's own senders (sitl/position_fixes.py) and pymavlink's parser."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.core.attitude import euler_from_quaternion
from autopilot.core.model import rotation_matrix
from autopilot.links.position_fix_input import (
    covariance_from_upper,
    from_gps_input,
    from_odometry,
    from_vision_position,
)
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.sensor_input import OdometrySample, PositionSample, Rejection
from sitl.nav_source import origin_from_params
from sitl.position_fixes import PositionFixes, upper_triangle
from sitl.truth import Motion

ETA = np.array([12.0, -7.5, 4.25, 0.05, -0.1, 2.0])
NU = np.array([0.4, -0.1, 0.05, 0.01, 0.02, -0.03])


def truth(t: float = 3.25) -> Motion:
    return Motion(t, ETA, NU, np.zeros(6), rotation_matrix(*ETA[3:]))


def parsed(data: bytes) -> Any:
    msgs = mavlink.MAVLink(None).parse_buffer(data)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


def noiseless(**over: float) -> PositionFixes:
    p = ParamSet({"USBL_NOISE": 0.0, "MOCAP_POS_SD": 0.0, "MOCAP_ATT_SD": 0.0, **over})
    return PositionFixes(p, lambda data: None)  # the tests read the encoded bytes


def test_gps_input_round_trip_to_local_ned() -> None:
    f = noiseless(USBL_ENABLE=1, USBL_NOISE=0.0)
    s = from_gps_input(parsed(f._usbl(truth())), origin_from_params(ParamSet()))
    assert isinstance(s, PositionSample) and s.t == pytest.approx(3.25)
    # degE7 steps are 1.1 cm in latitude (1e-7 deg * 111 km), less in longitude
    assert s.ned == pytest.approx(ETA[:3], abs=0.006)
    # accuracies 0 from a noiseless driver: the default 1 m
    assert np.diag(s.cov) == pytest.approx([1.0, 1.0, 1.0])


def test_gps_input_accuracy_and_rejections() -> None:
    o = origin_from_params(ParamSet())
    base = dict(time_usec=1_000_000, gps_id=0, ignore_flags=0, time_week_ms=0, time_week=0,
                fix_type=3, lat=int(25.6514e7), lon=int(-100.2895e7), alt=-3.0, hdop=0.0,
                vdop=0.0, vn=0.0, ve=0.0, vd=0.0, speed_accuracy=0.0, horiz_accuracy=0.3,
                vert_accuracy=0.5, satellites_visible=0)
    s = from_gps_input(mavlink.MAVLink_gps_input_message(**base), o)
    assert isinstance(s, PositionSample)
    assert s.ned[2] == pytest.approx(3.0)  # 3 m below the surface at height 0
    assert np.diag(s.cov) == pytest.approx([0.09, 0.09, 0.25])
    for change, reason in (({"fix_type": 2}, "no 3-D fix"), ({"ignore_flags": 1}, "2-D fix"),
                           ({"lat": int(95e7)}, "out of range"),
                           ({"alt": math.nan}, "out of range"),
                           ({"lat": int(27.0e7)}, "farther than")):
        r = from_gps_input(mavlink.MAVLink_gps_input_message(**(base | change)), o)
        assert isinstance(r, Rejection) and reason in r.reason


def test_vision_position_round_trip_and_unknown_covariance() -> None:
    f = noiseless(USBL_ENABLE=2, USBL_NOISE=0.3)
    m = parsed(f._usbl(truth()))
    s = from_vision_position(m)
    assert isinstance(s, PositionSample)
    assert np.linalg.norm(s.ned - ETA[:3]) < 0.3 * 6  # 0.3 m noise per axis
    assert np.diag(s.cov) == pytest.approx([0.09] * 3)
    m.covariance = [math.nan] + [0.0] * 20
    s2 = from_vision_position(m, default_sd=2.0)
    assert isinstance(s2, PositionSample) and np.diag(s2.cov) == pytest.approx([4.0] * 3)
    m.x = math.inf
    assert isinstance(from_vision_position(m), Rejection)


def test_odometry_round_trip_in_the_body_frame() -> None:
    f = noiseless(MOCAP_ENABLE=1)
    s = from_odometry(parsed(f._odometry(truth())))
    assert isinstance(s, OdometrySample) and s.t == pytest.approx(3.25)
    assert s.pos_ned == pytest.approx(ETA[:3], abs=1e-5)  # float32 on the wire
    w, x, y, z = s.quat_wxyz
    assert euler_from_quaternion(x, y, z, w) == pytest.approx(ETA[3:], abs=1e-6)
    assert s.vel_body == pytest.approx(NU[:3], abs=1e-6)
    assert s.pose_cov.shape == (6, 6) and s.vel_cov.shape == (3, 3)


def test_odometry_velocity_in_ned_is_rotated_into_the_body() -> None:
    # heading 90 deg (east), moving north at 1 m/s: in the body that is 1 m/s to port (-y)
    q = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    cov = upper_triangle([1e-4] * 6)
    m = mavlink.MAVLink_odometry_message(
        5_000_000, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED, 1.0, 2.0, 3.0, q,
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, cov, cov, 0, mavlink.MAV_ESTIMATOR_TYPE_VIO, 100)
    s = from_odometry(m)
    assert isinstance(s, OdometrySample)
    assert s.vel_body == pytest.approx([0.0, -1.0, 0.0], abs=1e-12)
    for change, reason in (({"frame_id": mavlink.MAV_FRAME_LOCAL_FRD}, "frame_id"),
                           ({"child_frame_id": mavlink.MAV_FRAME_BODY_NED}, "child_frame_id"),
                           ({"q": [2.0, 0.0, 0.0, 0.0]}, "quaternion norm"),
                           ({"x": math.nan}, "non-finite"), ({"vx": 30.0}, "speed")):
        r = from_odometry(_odo(m, change))
        assert isinstance(r, Rejection) and reason in r.reason, (change, r)
    unknown_v = from_odometry(_odo(m, {"vx": math.nan}))
    assert isinstance(unknown_v, OdometrySample) and np.isnan(unknown_v.vel_body).all()


def _odo(m: Any, change: dict[str, Any]) -> Any:
    fields = {k: getattr(m, k) for k in m.get_fieldnames()}
    fields.update(change)
    return mavlink.MAVLink_odometry_message(**fields)


def test_covariance_upper_triangle() -> None:
    # diag 1..6 and one off-diagonal (0, 1) = 0.5: element 1 of the upper triangle
    up = upper_triangle([1, 2, 3, 4, 5, 6])
    up[1] = 0.5
    c = covariance_from_upper(up)
    assert np.diag(c) == pytest.approx([1, 2, 3, 4, 5, 6]) and c[1, 0] == c[0, 1] == 0.5
    assert np.isnan(covariance_from_upper([math.nan] + [0.0] * 20)).all()
