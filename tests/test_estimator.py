"""The navigation estimator (autopilot/core/estimator.py), on synthetic truth: the paper's
helix with a slow attitude wobble and sensors of known noise (sitl/estimator_sim.py).

The filter's settings are the simulated sensors' noise: each bound below is derived from
that noise (or from the filter's own standard deviations) in the test's docstring, and the
seeds are fixed sets (1-10 for the claims, 11-20 held out), never picked per test.
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from autopilot.core.estimator import (
    BG_,
    DBA,
    DBG,
    DT,
    EARTH_RATE,
    Estimator,
    EstimatorSettings,
    Kind,
    OutputPredictor,
    OutputSettings,
    _Meas,
    euler_to_rotation_cov,
    quat_exp,
    quat_from_euler,
    quat_mul,
    rotation,
    still_gyro_bias,
)
from sitl.estimator_sim import SETTINGS, Log, Scenario, field_ned, run, truth

SEEDS = tuple(range(1, 11))
HOLD_OUT = tuple(range(11, 21))
AXES = {"x": 0, "y": 1, "z": 2, "psi": 5, "u": 6, "v": 7}


@cache
def helix(seed: int) -> Log:
    return run(Scenario(seed=seed))


def xyzw(q: np.ndarray) -> np.ndarray:
    return np.array([q[1], q[2], q[3], q[0]])


def started(t: float = 0.0, s: EstimatorSettings = SETTINGS) -> Estimator:
    tr = truth(t)
    est = Estimator(s)
    est.initialise(t, tr.p, tr.v, xyzw(quat_from_euler(*tr.euler)))
    return est


# ------------------------------------------------------------------ unit: models
def test_magnetometer_jacobian_is_the_derivative_of_the_tilt_compensated_heading() -> None:
    """The heading innovation's H against central differences of the model itself, at a
    tilted, turned attitude: the heading column is exactly 1 (a rotation about the vertical
    changes psi one for one) and the tilt columns are about -tan(inclination) cos(D - psi)
    and -tan(I) sin(D - psi) for rotations about north and east (60 deg: tan I = 1.73)."""
    est = started()
    q = quat_from_euler(0.1, -0.2, 0.7)
    est.initialise(0.0, np.zeros(3), np.zeros(3), xyzw(q))
    B = field_ned()

    def innovation(dth: np.ndarray) -> tuple[float, np.ndarray]:
        R_true = rotation(quat_mul(quat_exp(dth), est.x[6:10]))
        y, H, _ = est._model(_Meas(Kind.MAG, 0.0, R_true.T @ B, np.eye(1)), est.x,
                             np.zeros(3))
        return float(y[0]), H[0, DT:DT + 3]

    y0, H = innovation(np.zeros(3))
    assert abs(y0) < 1e-12  # the exact field gives a zero innovation
    h = 1e-6
    numeric = [(innovation(h * e)[0] - innovation(-h * e)[0]) / (2 * h) for e in np.eye(3)]
    np.testing.assert_allclose(H, numeric, atol=1e-6)
    assert H[2] == 1.0
    assert H[0] == pytest.approx(-math.tan(math.radians(60.0)) * math.cos(
        math.radians(5.0) - 0.7), rel=0.3)  # approximately: the tilt moves the frame


def test_magnetometer_never_corrects_roll_pitch_or_the_accelerometer_bias() -> None:
    """A magnetometer sample 20 deg off in heading (inside a wide gate) changes the heading
    and the gyro bias but leaves roll, pitch and b_a exactly as they were: their rows of the
    gain are zero (a Schmidt update), whatever the covariance's correlations."""
    s = replace(SETTINGS, gate_mag=1e9)
    est = started(s=s)
    # correlate tilt with heading so that an ordinary EKF would move the tilt
    est.P[DT, DT + 2] = est.P[DT + 2, DT] = 0.5 * math.sqrt(est.P[DT, DT] * est.P[DT + 2, DT + 2])
    phi, theta, psi = est.euler()
    ba = est.accel_bias()
    R_off = rotation(quat_from_euler(0.0, 0.0, math.radians(20.0)))
    m = est.rotation().T @ (R_off.T @ field_ned())
    r = est.update_mag(0.0, m, 2.5e-5)
    assert r.accepted
    phi2, theta2, psi2 = est.euler()
    assert phi2 == pytest.approx(phi, abs=1e-12) and theta2 == pytest.approx(theta, abs=1e-12)
    np.testing.assert_array_equal(est.accel_bias(), ba)
    assert abs(psi2 - psi) > math.radians(1.0)


def test_delayed_measurement_gives_the_state_of_an_on_time_one() -> None:
    """Time of validity, exactly: filter A is given a position fix when its IMU reaches the
    fix's time of validity, filter B the same fix 0.5 s (100 IMU samples) later. B restores
    its checkpoint, fuses and re-propagates, re-fusing the depth samples of the interval, so
    after the same samples both hold the same state and covariance (to rounding)."""
    a, b = started(), started()
    rng = np.random.default_rng(5)
    t_fix, fix = 1.0, truth(1.0).p + np.array([0.3, -0.2, 0.1])
    for k in range(1, 301):
        t = 0.005 * k
        g, f = rng.standard_normal(3) * 0.01, truth(t).f_body + rng.standard_normal(3) * 0.02
        for e in (a, b):
            e.predict(t, g, f)
            if k % 20 == 0:
                e.update_depth(t, truth(t).p[2] + 0.01, 1e-4)
        if abs(t - t_fix) < 1e-9:
            assert a.update_position(t_fix, fix, 0.09 * np.eye(3)).accepted
        if abs(t - t_fix - 0.5) < 1e-9:
            r = b.update_position(t_fix, fix, 0.09 * np.eye(3))
            assert r.accepted
    np.testing.assert_allclose(b.x, a.x, atol=1e-10)
    np.testing.assert_allclose(b.P, a.P, atol=1e-12)
    assert b.replayed_steps == 100


def test_too_old_and_future_measurements_are_refused() -> None:
    """The history holds history_s = 1 s: a time of validity 1.5 s back has no checkpoint
    ("too-old"), one 0.1 s after the newest IMU sample (beyond future_tol_s = 20 ms) is
    "future"; both are counted, neither fused."""
    est = started()
    for k in range(1, 401):
        est.predict(0.005 * k, np.zeros(3), truth(0.0).f_body)
    assert est.update_depth(2.0 - 1.5, 0.5, 1e-4).reason == "too-old"
    assert est.update_depth(2.1, 0.5, 1e-4).reason == "future"
    assert est.counters.rejected[Kind.DEPTH] == {"too-old": 1, "future": 1}


def test_static_alignment() -> None:
    """At rest the mean specific force is g [s theta, -c theta s phi, -c theta c phi] plus the
    accelerometer bias b_a: roll and pitch are recovered to within |b_a| / g (the bias is
    indistinguishable from tilt at rest) plus the averaged noise (0.021 m/s^2 per sample over
    400 samples: 1e-3 m/s^2, 1e-4 rad). Heading from the mean field to the mean heading noise
    of 1.5 deg / sqrt(100) plus the tilt error times tan(60 deg)."""
    rng = np.random.default_rng(3)
    e_true = np.array([0.05, -0.03, 1.2])
    R = rotation(quat_from_euler(*e_true))
    ba = 0.03 * rng.standard_normal(3)
    f = R.T @ np.array([0.0, 0.0, -9.80665]) + ba + 0.021 * rng.standard_normal((400, 3))
    m = (R.T @ field_ned()) + 0.005 * rng.standard_normal((100, 3))
    est = Estimator(SETTINGS)
    phi, theta, psi = est.align(0.0, f.mean(axis=0), m.mean(axis=0))
    tilt_bound = float(np.linalg.norm(ba)) / 9.80665 + 3e-4
    assert abs(phi - e_true[0]) < tilt_bound and abs(theta - e_true[1]) < tilt_bound
    assert abs(psi - e_true[2]) < math.radians(0.5) + tilt_bound * math.tan(math.radians(60))
    assert est.initialised and est.euler() == pytest.approx((phi, theta, psi), abs=1e-12)
    # the aligned start is the local origin: north and east known to align_origin_sd (1 mm),
    # the depth to init_pos_sd (1 cm), the depth sensor's to find
    d = est.sd()
    assert d["sd_x"] == d["sd_y"] == SETTINGS.align_origin_sd
    assert d["sd_z"] == SETTINGS.init_pos_sd


def test_still_gyro_bias_calibrates_at_rest_and_refuses_a_turning_start() -> None:
    """1 s at 200 Hz at rest: the mean rate is the bias, to the white noise's 6.9e-4 rad/s /
    sqrt(200) = 4.9e-5 rad/s (4 sigma asserted); its sd is that and the Earth's rotation
    (7.29e-5 rad/s, not modelled) in quadrature, 8.8e-5. A start turning at a growing rate
    (0 -> 0.02 rad/s: the halves' means 0.01 rad/s apart, over the 0.1 deg/s tolerance) and a
    mean beyond 5 turn-on sigmas are not still: None."""
    rng = np.random.default_rng(7)
    b = np.array([0.01, -0.005, 0.008])
    still = b + 6.9e-4 * rng.standard_normal((200, 3))
    got = still_gyro_bias(still, math.radians(0.1), math.radians(0.5))
    assert got is not None
    mean, sd = got
    assert np.all(np.abs(mean - b) < 4 * 6.9e-4 / math.sqrt(200))
    assert sd == pytest.approx(np.hypot(6.9e-4 / math.sqrt(200), EARTH_RATE), rel=0.15)
    turning = still + np.outer(np.linspace(0.0, 0.02, 200), [0.0, 0.0, 1.0])
    assert still_gyro_bias(turning, math.radians(0.1), math.radians(0.5)) is None
    assert still_gyro_bias(still + 0.1, math.radians(0.1), math.radians(0.5)) is None


def test_alignment_in_motion_keeps_wide_uncorrelated_tilt() -> None:
    """Aligned at rest, the tilt's prior is the accelerometer bias's alias (correlated with
    it); aligned while turning (still=False) the mean specific force held the vehicle's own
    acceleration and turn: roll and pitch get align_moving_tilt_sd (1 deg) on top of the
    alias's variance, not correlated with the bias; a given gyro bias is taken with its sd."""
    f = np.array([0.0, 0.0, -9.80665])
    m = field_ned()
    rest, moving = Estimator(SETTINGS), Estimator(SETTINGS)
    rest.align(0.0, f, m)
    bias = (np.array([1e-3, -2e-3, 3e-3]), np.full(3, 1e-4))
    moving.align(0.0, f, m, gyro_bias=bias, still=False)
    assert np.any(np.abs(rest.P[DT:DT + 2, DBA:DBA + 3]) > 0.0)
    assert np.all(moving.P[DT:DT + 2, DBA:DBA + 3] == 0.0)
    extra = np.diag(moving.P)[DT:DT + 2] - np.diag(rest.P)[DT:DT + 2]
    assert extra == pytest.approx([math.radians(1.0) ** 2] * 2)
    assert moving.x[BG_:BG_ + 3] == pytest.approx(bias[0])
    assert np.diag(moving.P)[DBG:DBG + 3] == pytest.approx([1e-8] * 3)


def test_first_dvl_after_a_moving_start_sets_velocity_and_position_only() -> None:
    """A start in motion drifts with the water: its velocity prior is align_moving_vel_sd
    (0.3 m/s) per axis, not rest's 0.05. 0.1 s of IMU at rest later, a DVL report of (0.3,
    -0.2, 0.05) m/s: at rest's prior its NIS is about (0.3^2 + 0.2^2 + 0.05^2) / 0.05^2 = 53,
    gated (16.27 for 3 dof); after a moving start it sets the velocity (a Schmidt update:
    attitude and biases held, bit for bit) and, through the prior's correlation P_pv ~ t
    P_vv, moves the position by about the 0.1 s times the velocity; the next report is an
    ordinary fusion."""
    f = np.array([0.0, 0.0, -9.80665])
    m = field_ned()
    rest, moving = Estimator(SETTINGS), Estimator(SETTINGS)
    rest.align(0.0, f, m)
    moving.align(0.0, f, m, still=False)
    assert np.diag(moving.P)[3:6] == pytest.approx([0.3 ** 2] * 3)
    assert np.diag(rest.P)[3:6] == pytest.approx([0.05 ** 2] * 3)
    for k in range(1, 21):
        for est in (rest, moving):
            assert est.predict(0.005 * k, np.zeros(3), f).accepted
    v = np.array([0.3, -0.2, 0.05])
    assert rest.update_dvl(0.1, v, 4e-6 * np.eye(3)).reason == "gated"
    before = moving.x.copy()
    got = moving.update_dvl(0.1, v, 4e-6 * np.eye(3))
    assert got.accepted and got.reason == "velocity-init"
    assert np.array_equal(moving.x[6:], before[6:])  # attitude and both biases held
    assert moving.velocity_ned() == pytest.approx(v, abs=1e-3)
    assert moving.position_ned()[:2] - before[:2] == pytest.approx(0.1 * v[:2], rel=0.1)
    for k in range(21, 41):
        moving.predict(0.005 * k, np.zeros(3), f)
    assert moving.update_dvl(0.2, v, 4e-6 * np.eye(3)).reason == "fused"


@pytest.mark.parametrize("pitch_deg", [0.0, 50.0])
def test_odometry_euler_covariance_maps_to_the_rotation_vector(pitch_deg: float) -> None:
    """MAVLink ODOMETRY's pose covariance is over (roll, pitch, yaw); the filter's attitude
    error is a rotation vector in NED, dtheta = R T^-1 d(roll, pitch, yaw). An isotropic
    Euler sigma^2 I maps to R T^-1 T^-T R^T sigma^2, whose eigenvalues are those of T^-1
    T^-T: level 1, 1, 1; at roll 0 and pitch theta, T^-1 = [[1, 0, -s], [0, 1, 0], [0, 0,
    c]], eigenvalues 1 and 1 -+ sin(theta) (0.234 and 1.766 at 50 deg: the sd up to 1.33
    times the Euler one)."""
    th = math.radians(pitch_deg)
    R = rotation(quat_from_euler(0.0, th, math.radians(30.0)))
    C = euler_to_rotation_cov(R, 4e-6 * np.eye(3))
    ev = np.sort(np.linalg.eigvalsh(C)) / 4e-6
    assert ev == pytest.approx(sorted([1.0 - math.sin(th), 1.0, 1.0 + math.sin(th)]),
                               abs=1e-9)


# ------------------------------------------------------------------ the helix flight
def test_helix_drift_and_depth() -> None:
    """100 s of the helix on IMU + magnetometer + depth + DVL, no position fixes (seeds 1-10).

    Horizontal drift: the DVL's white noise (1 cm/s per axis at 5 Hz) integrates to a random
    walk of sigma 0.01 m/s * sqrt(0.2 s * 100 s) = 4.5 cm per axis after 100 s (the filter's
    own sd_x, sd_y end at 4.6 cm); the distance travelled is 50 m (0.5 m/s), so 1 % = 0.5 m
    is 11 sigma: every seed must be far inside it, the largest drift is reported.
    Depth: 1 cm samples at 10 Hz with the velocity aided: the filter's sd_z is 3 mm; the
    RMSE after the first second must be at most 1 cm and the largest error 3 cm."""
    drifts = []
    for seed in SEEDS:
        log = helix(seed)
        t, e, sd = log.arrays()
        drifts.append(math.hypot(e[-1, 0], e[-1, 1]) / log.distance)
        after = t > 1.0
        assert math.sqrt(float(np.mean(e[after, 2] ** 2))) <= 0.01
        assert float(np.max(np.abs(e[after, 2]))) <= 0.03
        assert log.distance == pytest.approx(50.0, rel=0.01)
    assert max(drifts) <= 0.01
    assert max(drifts) <= 0.004  # 4 x the 0.1 % the noise implies


def _fractions(logs: list[Log]) -> dict[str, float]:
    t = np.concatenate([lg.arrays()[0] for lg in logs])
    e = np.concatenate([lg.arrays()[1] for lg in logs])
    sd = np.concatenate([lg.arrays()[2] for lg in logs])
    keep = t > 1.0
    return {k: float(np.mean(np.abs(e[keep, i]) <= 2.0 * sd[keep, i])) for k, i in AXES.items()}


@pytest.mark.parametrize("seeds", [SEEDS, HOLD_OUT], ids=["seeds-1-10", "hold-out-11-20"])
def test_consistency(seeds: tuple[int, ...]) -> None:
    """Each of x, y, z, psi, u, v has its true error within +-2 sigma of the filter's own
    standard deviation in 90-99 % of the samples (10 Hz, t > 1 s, pooled over the seeds).

    A Gaussian error with the right sigma is inside 2 sigma 95.4 % of the time. x and y are
    random walks (DVL noise integrated): one seed's samples are strongly correlated in time,
    so the fraction of one seed can be anywhere; pooled over 10 seeds its spread is about
    +-3 %, hence the 90-99 % band rather than 95 % exactly. Below 90 % is overconfidence,
    above 99 % a sigma at least ~1.3x too large."""
    fr = _fractions([helix(s) for s in seeds])
    for axis, f in fr.items():
        assert 0.90 <= f <= 0.99, (axis, fr)


def test_nis_of_each_kind_is_chi_square() -> None:
    """The normalised innovations squared of a consistent filter are chi-square with dim(y)
    degrees of freedom: mean 1 for depth and heading, 3 for the DVL. Pooled over 3 seeds
    (15,000 magnetometer, 3,000 depth, 1,500 DVL samples) the standard error of the mean is
    sqrt(2 m / N): under 0.04 for every kind, so +-10 % of m is a > 3 sigma band."""
    nis: dict[str, list[float]] = {"mag": [], "depth": [], "dvl": []}
    for seed in SEEDS[:3]:
        for t, kind, r in helix(seed).results:
            if t > 1.0 and math.isfinite(r.nis):  # type: ignore[attr-defined]
                nis[kind].append(r.nis)  # type: ignore[attr-defined]
    assert np.mean(nis["mag"]) == pytest.approx(1.0, rel=0.1)
    assert np.mean(nis["depth"]) == pytest.approx(1.0, rel=0.1)
    assert np.mean(nis["dvl"]) == pytest.approx(3.0, rel=0.1)


def test_latency_fused_at_time_of_validity_beats_fused_at_arrival() -> None:
    """A DVL 0.3 s late. The helix turns at 1/4 rad/s at 0.5 m/s: the velocity changes at
    0.125 m/s^2, so a report taken as current is 0.125 * 0.3 = 3.8 cm/s stale, four times
    the DVL noise; fused at its time of validity the body velocities keep the on-time error
    (about 4 mm/s RMS). Measured on seeds 1-3 over 60 s: the RMS error of u and v fused at
    arrival must be at least 4x that at the time of validity, and the latter under 1 cm/s."""
    for seed in SEEDS[:3]:
        rms = {}
        for at_arrival in (False, True):
            log = run(Scenario(seed=seed, duration=60.0, dvl_latency=0.3,
                               dvl_fuse_at_arrival=at_arrival))
            t, e, _ = log.arrays()
            rms[at_arrival] = math.sqrt(float(np.mean(e[t > 10.0, 6:8] ** 2)))
        assert rms[False] <= 0.01
        assert rms[True] >= 4.0 * rms[False], rms


# ------------------------------------------------------------------ faults
def test_dvl_zero_velocity_reports_are_rejected() -> None:
    """(0, 0, 0) exactly is the A50's invalid report: rejected with its own reason and
    counted, while the vehicle moves at 0.5 m/s (so it would otherwise be a 50-sigma
    innovation, or worse, fused as a stop)."""
    zeros = tuple(round(20.0 + 0.2 * i, 6) for i in range(10))
    log = run(Scenario(seed=1, duration=25.0, dvl_zero_at=zeros))
    reasons = [r.reason for t, k, r in log.results if k == "dvl"]  # type: ignore[attr-defined]
    assert reasons.count("zero-velocity") == 10
    est = Estimator(SETTINGS)
    est.initialise(0.0, np.zeros(3), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    assert est.update_dvl(0.0, np.zeros(3), 1e-4 * np.eye(3)).reason == "zero-velocity"
    assert est.counters.rejected[Kind.DVL]["zero-velocity"] == 1


def test_dvl_loss_dead_reckons_and_recovers() -> None:
    """Bottom lock lost from 40 s to 60 s (seeds 1-5).

    While lost the filter dead-reckons on the IMU: sd_u grows from its aided 4.5 mm/s by
    the accelerometer noise and the bias and tilt uncertainty acting for 20 s (to 0.1-0.2
    m/s), and the true error stays inside 3 sigma of it; time_since_velocity_aiding counts
    up to 19.8 s (last fix at 39.8 s + 0.2 s latency, read at 59.6 s = 19.8 s). Within 5 s
    of lock returning (first report valid at 60 s, arriving at 60.2 s) sd_u is back under
    1.5x its aided value, and the u, v errors are consistent with it again: pooled over the
    seeds, at least 90 % of the samples after 65 s within 2 sigma (a max over 500
    correlated samples would fail a consistent filter: 3 sigma is exceeded 0.27 % of the
    time)."""
    within: list[np.ndarray] = []
    for seed in SEEDS[:5]:
        seen: dict[str, float] = {}

        def hook(est: Estimator, t: float, seen: dict[str, float] = seen) -> None:
            if abs(t - 59.6) < 1e-6:
                seen["since"] = est.time_since_velocity_aiding()

        log = run(Scenario(seed=seed, duration=70.0, dvl_off=(40.0, 60.0)), hook)
        t, e, sd = log.arrays()
        aided = float(np.median(sd[(t > 30) & (t < 40), 6]))
        lost = (t > 41) & (t < 60)
        assert sd[np.argmin(abs(t - 59.9)), 6] > 10 * aided
        assert np.all(np.abs(e[lost, 6:8]) <= 3 * sd[lost, 6:8])
        assert np.all(np.abs(e[lost, 0:2]) <= 3 * sd[lost, 0:2])
        assert seen["since"] == pytest.approx(19.8, abs=0.011)
        back = (t >= 65.0)
        assert np.all(sd[back, 6] <= 1.5 * aided)
        within.append(np.abs(e[back, 6:8]) <= 2 * sd[back, 6:8])
        first = min(i for i, tt in enumerate(t) if tt > 60.2)
        assert sd[first, 6] < 3 * aided  # the first report after the loss is accepted
    assert float(np.mean(np.concatenate(within))) >= 0.90


def test_position_fix_outlier_is_gated() -> None:
    """USBL fixes at 1 Hz, latency 0.5 s, with a 1 m error added to the fix valid at 60 s.

    With fixes of sigma 0.1 m per axis (a good USBL, or a 3 D sigma of 0.17 m) the steady
    position sd is ~2 cm, the innovation sigma 0.10 m, so the outlier's NIS is about
    (1 / 0.10)^2 = 100 against the 3-dof gate 16.3: gated on every seed.
    At the issue's 0.3 m per axis the outlier is only 3.3 sigma (NIS about 11 + chi2(3)):
    no gate can separate it from good fixes; see test_position_outlier_at_0_3_m."""
    for seed in SEEDS[:5]:
        log = run(Scenario(seed=seed, duration=62.0, fix_period=1.0, fix_sd=0.1,
                           fix_outliers={60.0: np.array([1.0, 0.0, 0.0])}))
        fixes = [(t, r) for t, k, r in log.results if k == "fix"]
        outlier = [r for t, r in fixes if abs(t - 60.5) < 1e-6]
        assert outlier[0].reason == "gated", outlier  # type: ignore[attr-defined]
        assert outlier[0].nis > 50  # type: ignore[attr-defined]


def test_position_outlier_at_0_3_m() -> None:
    """At 0.3 m per axis (the issue's USBL) the 1 m outlier's NIS is non-central chi-square
    (3 dof, lambda = 1 / S_xx, S_xx = 0.09 + sd_x^2 = 0.091 m^2: lambda = 11): its
    probability of passing the 16.3 gate is ~60 %, so "gated" cannot be promised. What is
    promised: when it is accepted its pull on the estimate is the Kalman gain times 1 m,
    P_xx / S_xx = 0.001 / 0.091: about 1 cm, measured under 3 cm on seeds 1-5; and the NIS
    of the outlier exceeds the median NIS of the good fixes (2.4) on every seed."""
    for seed in SEEDS[:5]:
        errs = {}
        for outlier in (False, True):
            extra = {60.0: np.array([1.0, 0.0, 0.0])} if outlier else {}
            log = run(Scenario(seed=seed, duration=62.0, fix_period=1.0, fix_outliers=extra))
            t, e, _ = log.arrays()
            errs[outlier] = e[np.argmin(abs(t - 61.0)), 0]
            fixes = [(tt, r) for tt, k, r in log.results if k == "fix"]
            if outlier:
                nis = [r.nis for tt, r in fixes if abs(tt - 60.5) < 1e-6][0]  # type: ignore
                good = np.median([r.nis for tt, r in fixes if abs(tt - 60.5) > 1e-6])  # type: ignore
                assert nis > good
        assert abs(errs[True] - errs[False]) < 0.03


def test_magnetometer_offset_mid_run() -> None:
    """A hard-iron offset of (0.1, 0.05, 0) G appears at 50 s (body-fixed, 22 % of the
    0.5 G field, up to 27 deg of heading on the 0.25 G horizontal field): the heading
    innovations jump to tens of sigma and are gated (or the sample fails the field check);
    the heading dead-reckons on the gyro and sd_psi grows over the 50 s by the angle random
    walk (1e-4 rad/s/sqrt(Hz) * sqrt(50 s) = 0.04 deg), the bias random walk integrated
    (2e-5 * 50^1.5 / sqrt(3) = 0.23 deg) and the learnt bias's own sd (~1e-4 rad/s * 50 s =
    0.3 deg): about 0.4 deg, asserted under 0.5 deg, with the true heading error inside 3 of
    those sigmas throughout. Roll and pitch, which the magnetometer never corrects, keep the
    accuracy they had before."""
    for seed in SEEDS[:3]:
        log = run(Scenario(seed=seed, mag_offset_at=50.0, mag_offset=(0.1, 0.05, 0.0)))
        t, e, sd = log.arrays()
        late = [r for tt, k, r in log.results if k == "mag" and tt > 50.5]
        rejected = sum(not r.accepted for r in late)  # type: ignore[attr-defined]
        assert rejected >= 0.99 * len(late)
        before, after = (t > 20) & (t < 50), t > 50
        for i in (3, 4):
            assert np.max(np.abs(e[after, i])) <= max(3 * np.max(sd[after, i]),
                                                      1.5 * np.max(np.abs(e[before, i])))
        assert sd[-1, 5] <= math.radians(0.5)
        assert np.all(np.abs(e[after, 5]) <= 3 * sd[after, 5])


def test_non_finite_and_absurd_inputs_are_rejected_and_counted() -> None:
    """NaN or inf in any sample, and values no sensor of this vehicle can give (a depth above
    the surface by 10 m, a 50 m/s DVL speed, 1000 m/s^2, a non-positive-definite covariance)
    are rejected with their reason, counted per kind, and leave the state untouched."""
    est = started()
    est.predict(0.005, np.zeros(3), truth(0.0).f_body)
    x0, P0 = est.x.copy(), est.P.copy()
    nan3 = np.array([np.nan, 0.0, 0.0])
    I3 = 1e-4 * np.eye(3)
    t = 0.005
    assert est.predict(0.01, nan3, np.zeros(3)).reason == "non-finite"
    assert est.predict(0.01, np.zeros(3), np.array([0, 0, np.inf])).reason == "non-finite"
    assert est.predict(0.01, np.zeros(3), np.array([0, 0, 1000.0])).reason == "out-of-range"
    assert est.predict(0.0, np.zeros(3), np.zeros(3)).reason == "time-not-increasing"
    assert est.update_depth(t, math.nan, 1e-4).reason == "non-finite"
    assert est.update_depth(t, -10.0, 1e-4).reason == "out-of-range"
    assert est.update_dvl(t, nan3, I3).reason == "non-finite"
    assert est.update_dvl(t, np.array([50.0, 0, 0]), I3).reason == "out-of-range"
    assert est.update_dvl(t, np.array([0.5, 0, 0]), -I3).reason == "out-of-range"
    assert est.update_mag(t, nan3, 1e-4).reason == "non-finite"
    assert est.update_mag(t, np.array([5.0, 0, 0]), 1e-4).reason == "field-anomaly"
    assert est.update_position(math.inf, np.zeros(3), I3).reason == "non-finite"
    assert est.update_odometry(t, np.zeros(3), np.array([0, 0, 0, np.nan]), np.zeros(3),
                               I3, I3, I3).reason == "non-finite"
    np.testing.assert_array_equal(est.x, x0)
    np.testing.assert_array_equal(est.P, P0)
    c = est.counters
    assert c.rejected[Kind.IMU] == {"non-finite": 2, "out-of-range": 1,
                                    "time-not-increasing": 1}
    assert c.rejected[Kind.DEPTH] == {"non-finite": 1, "out-of-range": 1}
    assert c.rejected[Kind.DVL] == {"non-finite": 1, "out-of-range": 2}
    assert c.rejected[Kind.MAG] == {"non-finite": 1, "field-anomaly": 1}
    assert c.rejected_total(Kind.POSITION) == 1 and c.rejected_total(Kind.ODOMETRY) == 1
    assert not c.fused


def test_odometry_update() -> None:
    """Motion capture: a filter 0.1 m and 2 deg off (prior sd 0.1 m, 5 deg heading) given
    one exact ODOMETRY sample of sd 1 mm, 0.1 deg, 1 cm/s moves to within the Kalman
    weighting of the truth: residual = error * R / (P + R) = 0.1 m * 1e-6 / 0.01 = 1e-5 m,
    and heading 2 deg * (0.1/5)^2 = 1e-3 deg (plus cross terms, so bounds are 10x)."""
    s = replace(SETTINGS, init_pos_sd=0.1)
    tr = truth(0.0)
    est = Estimator(s)
    e = tr.euler + np.array([0.0, 0.0, math.radians(2.0)])
    est.initialise(0.0, tr.p + np.array([0.1, 0.0, 0.0]), tr.v, xyzw(quat_from_euler(*e)))
    r = est.update_odometry(0.0, tr.p, xyzw(quat_from_euler(*tr.euler)), tr.v_body,
                            1e-6 * np.eye(3), math.radians(0.1) ** 2 * np.eye(3),
                            1e-4 * np.eye(3))
    assert r.accepted
    assert np.max(np.abs(est.position_ned() - tr.p)) < 1e-4
    assert abs(est.euler()[2] - tr.euler[2]) < math.radians(1e-2)
    assert np.max(np.abs(est.velocity_body() - tr.v_body)) < 1e-2


def test_health_outputs() -> None:
    """After 20 s of the helix the filter reports converged (tilt sd < 2 deg, heading < 5,
    speed < 0.1 m/s, depth < 0.1 m), test ratios below 1 for the aided kinds, no position
    ratio (no fixes), velocity aiding 0.2-0.4 s old (the DVL's latency plus up to one
    period), and sd_* keys for every log column."""
    seen: dict[str, object] = {}

    def hook(est: Estimator, t: float) -> None:
        if abs(t - 20.0) < 1e-6:
            seen["conv"] = est.converged()
            seen["ratios"] = est.status_ratios()
            seen["since"] = est.time_since_velocity_aiding()
            seen["sd"] = est.sd()

    run(Scenario(seed=1, duration=20.0), hook)
    assert seen["conv"] is True
    ratios = seen["ratios"]
    assert isinstance(ratios, dict)
    assert all(0.0 < ratios[k] < 1.0 for k in ("velocity", "pos_vert", "compass"))
    assert ratios["pos_horiz"] == 0.0
    assert 0.2 <= float(seen["since"]) <= 0.4  # type: ignore[arg-type]
    assert set(seen["sd"]) == {"sd_x", "sd_y", "sd_z", "sd_phi", "sd_theta",  # type: ignore
                               "sd_psi", "sd_u", "sd_v", "sd_w"}
    assert not Estimator(SETTINGS).converged()


def test_water_current_from_water_track() -> None:
    """With current_estimate on and a DVL that also reports velocity through the water
    (R^T (v - v_c), 1 cm/s at 5 Hz; the A50 does not, so the state is off by default), a
    constant current of (0.3, 0.1, 0) m/s is learnt. A water-track report gives v_c to
    sqrt(0.01^2 + 0.0045^2) = 1.1 cm/s (its noise and that of the aided v), variance r =
    1.2e-4; the Gauss-Markov model (mu 0.05/s, sd 0.3 m/s) adds q = 2 mu sd^2 = 0.009 m^2/s^2
    per second, 0.0018 over one 0.2 s report period and as much over the 0.2 s latency, so
    the sd read now is sqrt(r + 0.0018) = 4.4 cm/s just before a report is fused: asserted
    under 5 cm/s per horizontal axis after 30 s, with the error within 3 sd."""
    s = replace(SETTINGS, current_estimate=True)
    for seed in SEEDS[:3]:
        seen: dict[str, np.ndarray] = {}

        def hook(est: Estimator, t: float, seen: dict[str, np.ndarray] = seen) -> None:
            if abs(t - 30.0) < 1e-6:
                seen["vc"] = est.current_ned()
                seen["sd"] = np.sqrt(np.diag(est.P)[15:18])

        log = run(Scenario(seed=seed, duration=30.0, current=(0.3, 0.1, 0.0),
                           water_track=True, settings=s), hook)
        err = seen["vc"] - np.array([0.3, 0.1, 0.0])
        assert np.all(seen["sd"][:2] < 0.05)
        assert np.all(np.abs(err) <= 3 * seen["sd"]), (err, seen["sd"])
        fused = [r for _, k, r in log.results if k == "dvl_water"]
        assert sum(r.accepted for r in fused) >= 0.99 * len(fused)  # type: ignore[attr-defined]


def test_usbl_fixes_bound_the_horizontal_error() -> None:
    """USBL-style fixes (0.3 m per axis, 1 Hz, 0.5 s latency) on top of the DVL flight. The
    DVL random walk grows the position variance by (1 cm/s)^2 * 0.2 s = 2e-5 m^2 per second;
    against fixes of r = 0.09 m^2 a second apart the steady variance is about sqrt(q r) =
    1.3e-3 m^2: sd 3.7 cm per axis, no growth. Asserted on seeds 1-3: horizontal RMSE over
    50-100 s at most 0.2 m (the issue's figure, 4 sigma of the 2 D error), sd_x at 100 s
    within 20 % of sd_x at 50 s (bounded), and under 5 cm."""
    for seed in SEEDS[:3]:
        log = run(Scenario(seed=seed, fix_period=1.0))
        t, e, sd = log.arrays()
        late = t > 50.0
        assert math.sqrt(float(np.mean(e[late, 0] ** 2 + e[late, 1] ** 2))) <= 0.2
        s50, s100 = sd[np.argmin(abs(t - 50.0)), 0], sd[-1, 0]
        assert abs(s100 / s50 - 1.0) < 0.2 and s100 < 0.05


def test_motion_capture_odometry() -> None:
    """Motion capture ODOMETRY at 50 Hz, 20 ms late: position 1 mm, attitude 0.2 deg (a
    rotation in NED), body velocity 1 cm/s per axis, plus the IMU. With 50 position samples
    a second of 1 mm the position sd settles near 1 mm / sqrt(few) (~0.5 mm): the position
    RMSE over 10-30 s must be at most 1 cm (the issue's figure) and in fact under 2 mm; the
    heading RMSE under 0.2 deg (the samples' own noise)."""
    for seed in SEEDS[:2]:
        log = run(Scenario(seed=seed, duration=30.0, odometry_period=0.02, dvl_period=math.inf,
                           mag_period=math.inf))
        t, e, _ = log.arrays()
        late = t > 10.0
        rmse = math.sqrt(float(np.mean(np.sum(e[late, 0:3] ** 2, axis=1))))
        assert rmse <= 0.002
        assert math.sqrt(float(np.mean(e[late, 5] ** 2))) < math.radians(0.2)
        fused = [r for _, k, r in log.results if k == "odometry"]
        assert sum(r.accepted for r in fused) >= 0.99 * len(fused)  # type: ignore[attr-defined]


# ------------------------------------------------------------------ the controller's output
def _level_state(v_ned: tuple[float, float, float] = (0.5, 0.0, 0.0)) -> np.ndarray:
    x = np.zeros(16)
    x[3:6] = v_ned
    x[6] = 1.0  # q = identity: level, heading north
    return x


def test_output_predictor_spreads_a_correction_over_tau() -> None:
    """A DVL update moves the filter's velocity by Delta = 1 cm/s at once. The output predictor
    (tau 0.5 s, IMU at 200 Hz) leaves the output where it was at that instant, then: e_v[k] =
    Delta beta^k, beta = exp(-dt / tau), so the output's velocity is v - Delta exp(-t / tau);
    the output's position, integrating its own velocity, trails by e_p[k] = k dt beta^k Delta
    = Delta t exp(-t / tau) (the discrete solution of e_p' = e_v - e_p / tau), largest at t =
    tau, Delta tau / e = 1.8 mm. The largest change of the output's velocity over one 10 ms
    control step is Delta (1 - beta^2) ~ Delta dt_c / tau = 0.2 mm/s: 2 % of the step. (The
    proportional law alone, integral 0; the integral action: the two tests after this one.)"""
    op = OutputPredictor(OutputSettings(tau_s=0.5, rate_cutoff_hz=10.0, integral=0.0))
    dt, tau, delta = 0.005, 0.5, 0.01
    x0 = _level_state()
    x1 = x0.copy()
    x1[3] += delta
    op.correct(x0, x1)
    p, v, q, _ = op.state(x1)
    np.testing.assert_allclose(v, x0[3:6], atol=1e-15)  # no jump at the update
    np.testing.assert_allclose(q, x0[6:10], atol=1e-15)
    still = np.zeros(3)
    f_level = np.array([0.0, 0.0, -9.80665])
    vs = [v[0]]
    for k in range(1, 201):
        op.predict(dt, x1, still, f_level)
        p, v, _, _ = op.state(x1)
        t = k * dt
        assert v[0] == pytest.approx(x1[3] - delta * math.exp(-t / tau), abs=1e-12)
        assert p[0] == pytest.approx(x1[0] - delta * t * math.exp(-t / tau), abs=1e-12)
        vs.append(v[0])
    steps = np.abs(np.diff(vs[::2]))  # per 10 ms control step
    assert steps.max() == pytest.approx(delta * (1 - math.exp(-0.01 / tau)), rel=1e-9)
    assert steps.max() < 0.021 * delta


def test_output_predictor_integral_action_is_critically_damped() -> None:
    """With the integral action (default, k = 0.25 / tau^2 on the integral I of e: e' = -e /
    tau - k I, I' = e), s^2 + s / tau + 1 / (4 tau^2) = (s + 1 / (2 tau))^2: a double root,
    the fastest response without oscillation. From e(0) = Delta, e'(0) = -Delta / tau (I(0) =
    0): e(t) = Delta (1 - t / (2 tau)) exp(-t / (2 tau)). Its first slope is the
    proportional law's (no harsher on a step), it crosses zero at 2 tau and undershoots by
    Delta / e^2 = 13.5 % at 4 tau (the integral must return to zero, so the area under e
    does). The discrete law (decay exp(-dt / tau), then I += e dt, e -= k I dt) is within
    0.1 % of Delta of it at 200 Hz (measured 0.044 %)."""
    dt, tau, delta = 0.005, 0.5, 0.01
    op = OutputPredictor(OutputSettings(tau_s=tau))
    x0 = _level_state()
    x1 = x0.copy()
    x1[3] += delta
    op.correct(x0, x1)
    f_level = np.array([0.0, 0.0, -9.80665])
    low = 0.0
    for k in range(1, 801):
        op.predict(dt, x1, np.zeros(3), f_level)
        t = k * dt
        _, v, _, _ = op.state(x1)
        e = x1[3] - v[0]
        assert e == pytest.approx(delta * (1 - t / (2 * tau)) * math.exp(-t / (2 * tau)),
                                  abs=1e-3 * delta)
        low = min(low, e)
    assert low == pytest.approx(-delta / math.e ** 2, rel=0.01)


def test_output_predictor_integral_action_removes_the_lag_of_steady_corrections() -> None:
    """The filter corrected by the same delta = 1e-5 m/s at every IMU sample (a bias the
    filter learns slowly, so every update pulls its velocity the same way: measured in process
    on motion capture, the output's velocity 30-100 mm/s behind the filter's for 15 s): the
    proportional law's output lags by the sum of the decaying corrections, delta beta / (1 -
    beta) = 99.5 delta (tau / dt); with the integral action the lag goes to zero (within one
    correction, delta, between two samples)."""
    dt, tau, delta = 0.005, 0.5, 1e-5
    f_level = np.array([0.0, 0.0, -9.80665])
    lag = {}
    for integral in (0.0, 0.25):
        op = OutputPredictor(OutputSettings(tau_s=tau, integral=integral))
        x = _level_state()
        for _ in range(4000):  # 20 s = 40 tau
            after = x.copy()
            after[3] += delta
            op.correct(x, after)
            x = after
            op.predict(dt, x, np.zeros(3), f_level)
        lag[integral] = x[3] - op.state(x)[1][0]
    beta = math.exp(-dt / tau)
    assert lag[0.0] == pytest.approx(delta * beta / (1 - beta), rel=1e-6)
    assert abs(lag[0.25]) <= 1.001 * delta, lag


def test_output_predictor_without_corrections_is_the_filter() -> None:
    """With no measurement fused the output is the filter's own state exactly (the IMU carries
    the motion; only corrections are smoothed, so there is no lag on the motion), and the body
    rate is the gyro less the bias through the first-order low-pass: for a constant rate it
    converges to it, and a white gyro noise of sd sigma comes out with sd sigma sqrt(alpha /
    (2 - alpha)), alpha = dt / (dt + 1 / (2 pi f_c)) = 0.2391 at 200 Hz and 10 Hz: 0.37 sigma.
    Over 20,000 samples the sample sd must be within +-5 %: the output is an AR(1) series of
    coefficient rho = 1 - alpha = 0.76, N_eff = N (1 - rho) / (1 + rho) = 2,700 independent
    samples, the sd's relative standard error 1 / sqrt(2 N_eff) = 1.4 %: 5 % is 3.6 of it."""
    op = OutputPredictor()
    x = _level_state((0.3, -0.1, 0.05))
    x[10:13] = (0.01, -0.02, 0.005)  # gyro bias
    x[0:3] = (1.0, 2.0, 3.0)
    rng = np.random.default_rng(7)
    omega = np.array([0.02, -0.01, 0.1])
    out = []
    for _ in range(20000):
        gyro = omega + x[10:13] + 0.001 * rng.standard_normal(3)
        op.predict(0.005, x, gyro, np.array([0.0, 0.0, -9.8]))
        p, v, q, w = op.state(x)
        out.append(w)
    np.testing.assert_array_equal(p, x[0:3])
    np.testing.assert_array_equal(v, x[3:6])
    np.testing.assert_allclose(q, x[6:10], atol=1e-15)
    w = np.array(out[100:])
    np.testing.assert_allclose(w.mean(axis=0), omega, atol=1e-4)
    alpha = 0.005 / (0.005 + 1.0 / (2 * math.pi * 10.0))
    assert alpha == pytest.approx(0.2391, abs=1e-4)
    expect = 0.001 * math.sqrt(alpha / (2 - alpha))
    np.testing.assert_allclose(w.std(axis=0), expect, rtol=0.05)


def test_output_predictor_bias_correction_reaches_the_attitude_smoothly() -> None:
    """A gyro-bias correction Delta b_g = 1e-3 rad/s about z: the output's rate is (gyro -
    b_g + e_bg), so until e_bg has decayed the output turns faster than the filter and its
    attitude error e_th obeys e_th' = -R e_bg - e_th / tau: e_th = -Delta t exp(-t / tau)
    (here R = I), at most Delta tau / e = 0.18 mrad; and the output's rate goes to the
    filter's as Delta exp(-t / tau)."""
    op = OutputPredictor(OutputSettings(tau_s=0.5, rate_cutoff_hz=1e6, integral=0.0))
    x0 = _level_state((0.0, 0.0, 0.0))
    x1 = x0.copy()
    x1[12] += 1e-3
    op.correct(x0, x1)
    for k in range(1, 201):
        op.predict(0.005, x1, np.zeros(3), np.array([0.0, 0.0, -9.80665]))
        t = 0.005 * k
        _, _, q, w = op.state(x1)
        assert w[2] == pytest.approx(-x1[12] + 1e-3 * math.exp(-t / 0.5), abs=1e-9)
        # q_o = exp(-e_th) q with e_th_z = -Delta t e^(-t/tau): the output yaw is +Delta t ...
        assert 2 * q[3] == pytest.approx(1e-3 * t * math.exp(-t / 0.5), rel=1e-6)
