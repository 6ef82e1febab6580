"""The estimator's velocity reset (autopilot/core/estimator.py, ``vel_reset_*``): after a long
time without velocity aiding, the dead-reckoned velocity may be wrong by more than the gate
allows, and every DVL report would then be refused for ever (measured on the stack: 20 s
without bottom lock in POSHOLD, then every report gated, velocity test ratio 22.75). Two
refused reports in a row that agree with each other say the DVL is right and the velocity
wrong: the velocity prior is dropped and the report fused, as EKF3 resets its velocity when
aiding resumes after a timeout. One outlier alone, or two that disagree, reset nothing.
And a pose-only ODOMETRY (no velocity) is fused."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.estimator import Estimator, EstimatorSettings
from autopilot.vehicle.navigator import Navigator
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.sensor_input import DepthSample, ImuSample, MagSample, OdometrySample
from sitl.mag_sim import earth_field_ned

G = 9.80665
RATE = 200.0
COV = np.eye(3) * 0.01 ** 2  # a DVL report's covariance, (1 cm/s)^2


def at_rest_then_biased(bias: float, seconds: float) -> Estimator:
    """Level at rest, the DVL fused for 1 s; then ``seconds`` without DVL while the
    accelerometer reads ``bias`` m/s^2 more along x than the vehicle (still at rest) does:
    the filter dead-reckons a velocity of about bias * seconds that is not there."""
    est = Estimator(EstimatorSettings(), RATE)
    est.initialise(0.0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    f = np.array([0.0, 0.0, -G])
    t, k = 0.0, 0
    end = 1.0 + seconds
    while t < end:
        k += 1
        t = k / RATE
        est.predict(t, np.zeros(3), f + (np.array([bias, 0, 0]) if t > 1.0 else 0.0))
        if t <= 1.0 and k % 40 == 0:  # 5 Hz
            assert est.update_dvl(t, np.array([1e-4, 0, 0]), COV).accepted
    return est


def test_two_agreeing_refused_reports_reset_the_velocity() -> None:
    est = at_rest_then_biased(0.5, 6.0)  # ~3 m/s dead-reckoned, far beyond the gate
    assert est.velocity_body()[0] > 2.0
    t = est.t
    first = est.update_dvl(t - 0.2, np.array([1e-4, 0, 0]), COV)
    assert first.reason == "gated" and first.test_ratio > 1.0
    second = est.update_dvl(t, np.array([1e-4, 0, 0]), COV)
    assert second.accepted and second.reason == "velocity-reset"
    assert abs(est.last_reset_gap - 6.0) < 0.01  # the last report fused at t = 1 s
    assert np.allclose(est.velocity_body(), 0.0, atol=0.02), est.velocity_body()
    # aided again: the next report is fused normally, within its gate
    for i in range(1, 4):
        est.predict(t + i / RATE, np.zeros(3), np.array([0.0, 0.0, -G]))
    assert est.update_dvl(est.t, np.array([1e-4, 0, 0]), COV).reason == "fused"


def test_one_outlier_or_two_disagreeing_reports_reset_nothing() -> None:
    est = at_rest_then_biased(0.5, 6.0)
    t = est.t
    before = est.velocity_body().copy()
    assert est.update_dvl(t - 0.6, np.array([1e-4, 0, 0]), COV).reason == "gated"
    assert est.update_dvl(t - 0.3, np.array([-0.5, 0, 0]), COV).reason == "gated"  # 0.5 apart
    assert np.allclose(est.velocity_body(), before)
    short = at_rest_then_biased(1.5, 3.0)  # within vel_reset_after (5 s): no reset yet
    t = short.t
    assert short.update_dvl(t - 0.2, np.array([1e-4, 0, 0]), COV).reason == "gated"
    assert short.update_dvl(t, np.array([1e-4, 0, 0]), COV).reason == "gated"


def test_pose_only_odometry_is_fused() -> None:
    """MAVLink ODOMETRY with NaN velocity means "pose only" (a VIO or motion capture that
    sends no velocity): the Navigator fuses the pose, the velocity rows given the estimate's
    own velocity with a variance that carries no information (before, the whole message was
    refused as non-finite)."""
    p = ParamSet({"NAV_SOURCE": 2})
    nav = Navigator(p)
    field = earth_field_ned(p["MAG_INTENS"], p["MAG_INC"], p["MAG_DEC"]) + np.array(
        [p["MAG_OFS_X"], p["MAG_OFS_Y"], p["MAG_OFS_Z"]])
    for k in range(1, 260):  # 1.3 s at rest, level, heading north: the static alignment
        t = k / RATE
        nav.feed(ImuSample(t, np.zeros(3), np.array([0.0, 0.0, -G]), 1e-8, 1e-6))
        if k % 4 == 0:
            nav.feed(MagSample(t, field, 1e-5))
            nav.feed(DepthSample(t, 1.0, 1e-4, math.nan))
    assert nav.aligned
    nan3 = np.full(3, math.nan)
    r = nav.feed(OdometrySample(nav.est.t, np.array([0.0, 0.0, 1.0]),
                                np.array([1.0, 0.0, 0.0, 0.0]), nan3,
                                np.eye(6) * 1e-4, np.full((3, 3), math.nan)))
    assert r is not None and r.accepted, r
    assert "odometry" in nav.last_fused
