"""The estimator's position reset (autopilot/core/estimator.py, ``pos_reset_*``). The static
alignment starts the position at the origin with a 1 cm prior, an assumption: a vehicle in a
current drifts while it aligns (in process, seed 1 on the paper's currents, 0.1-0.3 m in the
second of alignment). The first motion-capture pose then disagreed with that prior by tens of
its sigmas, and so did every later one: measured, 437 of 1499 ODOMETRY messages gated and a
horizontal error of 1.8 m RMSE from a 1 mm sensor, until the dead-reckoned covariance had grown
enough to let one through, 8 s later.

As EKF3 resets its position to a position source when that aiding starts, the first fix of a
position source that the gate refuses replaces the prior (ODOMETRY's velocity as well, which
it measures too); later, after ``pos_reset_after`` without a fix fused, two refused fixes in a
row whose innovations agree reset it. One outlier while aided, or two that disagree, reset
nothing. And the depth sensor's readings at the surface (the last test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.core.estimator import Estimator, EstimatorSettings

G = 9.80665
RATE = 200.0
FIX_SD = 0.05  # m per axis
COV = np.eye(3) * FIX_SD ** 2
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])  # x, y, z, w


def at_rest(seconds: float, est: Estimator | None = None) -> Estimator:
    """Level and at rest for ``seconds`` more (the IMU exact), no aiding."""
    if est is None:
        est = Estimator(EstimatorSettings(), RATE)
        est.initialise(0.0, np.zeros(3), np.zeros(3), LEVEL)
    k0 = int(round(est.t * RATE))
    for k in range(k0 + 1, k0 + int(round(seconds * RATE)) + 1):
        est.predict(k / RATE, np.zeros(3), np.array([0.0, 0.0, -G]))
    return est


def test_a_first_fix_the_gate_refuses_replaces_the_aligned_start() -> None:
    """Aligned at the origin, the vehicle is in fact at (0.4, -0.3, 0) m: 40 and 30 prior
    sigmas away, NIS ~ 0.25 / (0.01^2 + 0.05^2) = 96 against the 16.3 gate. The fix is fused
    as a reset: the position becomes the fix's (its prior 100 m, so the gain is ~1), its sd
    the fix's 5 cm; the next fix is fused normally, and a 1 m outlier after it is gated,
    not a reset (a fix was fused 1 s before)."""
    est = at_rest(1.0)
    truth = np.array([0.4, -0.3, 0.0])
    r = est.update_position(est.t, truth, COV)
    assert r.accepted and r.reason == "position-reset", r
    assert r.test_ratio > 1.0  # the gate refused it first
    assert np.allclose(est.position_ned(), truth, atol=1e-3), est.position_ned()
    assert math.isclose(est.sd()["sd_x"], FIX_SD, rel_tol=0.01), est.sd()
    at_rest(1.0, est)
    assert est.update_position(est.t, truth, COV).reason == "fused"
    at_rest(1.0, est)
    outlier = est.update_position(est.t, truth + np.array([1.0, 0.0, 0.0]), COV)
    assert outlier.reason == "gated", outlier
    assert np.allclose(est.position_ned(), truth, atol=0.01)


def test_a_first_fix_within_the_gate_is_fused_as_any_other() -> None:
    """The alignment's start was right (2 cm away, NIS ~ 0.16): no reset, a normal update."""
    est = at_rest(1.0)
    r = est.update_position(est.t, np.array([0.02, 0.0, 0.0]), COV)
    assert r.reason == "fused", r


def test_a_first_odometry_refused_resets_position_and_velocity_not_attitude() -> None:
    """ODOMETRY (motion capture) 0.3 m away and 0.2 m/s faster than the dead-reckoned state:
    both priors replaced, the attitude's kept (its innovation was zero, its sd unchanged)."""
    est = at_rest(1.0)
    tilt_sd = est.sd()["sd_phi"]
    pos, vel = np.array([0.3, 0.0, 0.0]), np.array([0.2, 0.0, 0.0])
    r = est.update_odometry(est.t, pos, LEVEL, vel, np.eye(3) * 1e-6, np.eye(3) * 4e-6,
                            np.eye(3) * 1e-4)
    assert r.accepted and r.reason == "position-reset", r
    assert np.allclose(est.position_ned(), pos, atol=1e-4)
    assert np.allclose(est.velocity_body(), vel, atol=1e-3)
    assert est.sd()["sd_phi"] <= tilt_sd


def test_after_a_long_gap_two_agreeing_refused_fixes_reset_one_alone_does_not() -> None:
    """Fixes fused for 2 s, then none for 6 s (> pos_reset_after 5 s), while the vehicle,
    unknown to the filter, was moved 30 m (the 6 s of dead reckoning at rest grow the
    horizontal sd to 2.5 m, mostly the tilt from the unlearnt gyro bias times g, integrated
    twice: 30 m is 12 of those, beyond the gate's 4): one refused fix resets nothing, a second whose
    innovation disagrees by more than 0.5 m neither; a third agreeing with the second
    resets, and the position is the fix's."""
    est = at_rest(0.5)
    for _ in range(4):
        at_rest(0.5, est)
        assert est.update_position(est.t, np.zeros(3), COV).accepted
    at_rest(6.0, est)
    moved = np.array([30.0, 0.0, 0.0])
    first = est.update_position(est.t, moved, COV)
    assert first.reason == "gated"
    at_rest(0.5, est)
    other = est.update_position(est.t, moved + np.array([0.0, 1.0, 0.0]), COV)
    assert other.reason == "gated"  # disagrees with the first by 1 m
    at_rest(0.5, est)
    third = est.update_position(est.t, moved + np.array([0.0, 1.1, 0.0]), COV)
    assert third.accepted and third.reason == "position-reset", third
    assert np.allclose(est.position_ned(), moved + np.array([0.0, 1.1, 0.0]), atol=1e-3)


def test_surface_readings_are_depths_known_to_a_tenth_of_a_metre() -> None:
    """At the surface the pressure sensor may read the air, depth 0 (+ noise), whatever the
    port's height above the water. In process on the paper's helix the vehicle rises
    0.03-0.24 m out of the water at the start (the plant models no surface): fused as depths
    of 2 mm sd, those readings pinned the estimate at 0 while the IMU said it was rising, the
    vertical velocity went 0.1 m/s wrong within 0.3 s, and every later depth sample was gated
    (1,460 of 1,500 at EKF_ACC_NSE 0.002, diverging; the large default process noise hid it).
    A reading within 3 of its sigmas of the surface is now a depth known to surface_sd (0.1 m,
    the height the port may stand out of the water): an estimate 10 cm above the water moves
    by the gain P / (P + 0.01) times 10 cm, P = (1 cm)^2 here: about 1 mm, not the 9.6 cm of a
    2 mm reading; it still bounds the depth's sd (a vehicle at the surface can arm). If the
    reading says the estimate is too deep beyond 3 sigma of the innovation, it is a depth as
    any other (here gated: 0.3 m against 1 cm)."""
    sd = 0.002
    est = Estimator(EstimatorSettings(), RATE)
    est.initialise(0.0, np.array([0.0, 0.0, -0.1]), np.zeros(3), LEVEL)  # 10 cm above
    at_rest(0.1, est)
    r = est.update_depth(est.t, 0.001, sd ** 2)
    assert r.accepted
    assert est.position_ned()[2] == pytest.approx(-0.1 + 0.101 / 101, abs=3e-4)
    deep = Estimator(EstimatorSettings(), RATE)  # the estimate 0.3 m deep: the reading says no
    deep.initialise(0.0, np.array([0.0, 0.0, 0.3]), np.zeros(3), LEVEL)
    at_rest(0.1, deep)
    assert deep.update_depth(deep.t, 0.001, sd ** 2).reason == "gated"
    floating = Estimator(EstimatorSettings(), RATE)  # at the surface for 60 s: sd bounded
    floating.initialise(0.0, np.zeros(3), np.zeros(3), LEVEL)
    for _ in range(60 * 25):
        at_rest(0.04, floating)
        assert floating.update_depth(floating.t, 0.0, sd ** 2).accepted
    assert floating.sd()["sd_z"] < 0.05
