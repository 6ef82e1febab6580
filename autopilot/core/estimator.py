"""Navigation estimator: an error-state extended Kalman filter (ESKF) on IMU, depth,
magnetometer, DVL, position fixes (USBL) and external odometry. Pure core code: samples and
their times of validity in, estimate and health out; no clock, no I/O, no parameter look-up
(the frozen :class:`EstimatorSettings` is pushed in). Equations and measured figures:
docs/estimator.md.

Nominal state ``x`` (float64, ``NX`` = 16, or 19 with the water current):

* ``p`` position NED (m), ``v`` velocity NED (m/s) over ground,
* ``q`` attitude quaternion (w, x, y, z) rotating body FRD vectors into NED (R(Theta) of
  eq. (4); the public API uses (x, y, z, w) like autopilot.core.attitude and DroneCAN),
* ``b_g`` gyro bias (rad/s), ``b_a`` accelerometer bias (m/s^2), body frame,
* optionally ``v_c`` the water current NED (m/s), first-order Gauss-Markov (eq. (16)'s
  model, per axis), observable through water-track velocity (``update_dvl_water``).

Error state ``dx`` (``n`` = 15 or 18): dp, dv, dtheta, db_g, db_a[, dv_c]; the attitude error
is a small rotation in NED ("global"): R_true = (I + [dtheta]x) R_hat.

Latency: every IMU sample leaves a checkpoint (time, nominal state, covariance, the sample)
in a ring buffer of ``history_s`` seconds. A measurement is fused at the checkpoint nearest to
its time of validity; when that is in the past, the filter restores that checkpoint, fuses,
and re-propagates through the stored IMU samples to now, re-fusing on the way the measurements
already accepted in that interval (in their order). The result equals a filter that received
every measurement on time (up to the half IMU period of the nearest-checkpoint rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from autopilot.core import dynamics
from autopilot.core.angles import wrap
from autopilot.core.attitude import quaternion_from_euler
from autopilot.core.jit import njit

Arr = NDArray[np.float64]

GRAVITY = 9.80665  # m/s^2, standard gravity, NED down is +z
EARTH_RATE = 7.292115e-5  # rad/s, the Earth's rotation (not modelled: the still bias's floor)

# nominal state layout
P_, V_, Q_, BG_, BA_, VC_ = 0, 3, 6, 10, 13, 16
# error state layout
DP, DV, DT, DBG, DBA, DVC = 0, 3, 6, 9, 12, 15


class Kind(IntEnum):
    """Measurement kinds (counters and test ratios are per kind)."""

    IMU = 0
    DEPTH = 1
    MAG = 2
    DVL = 3
    POSITION = 4
    ODOMETRY = 5
    DVL_WATER = 6


@dataclass(frozen=True)
class EstimatorSettings:
    """Everything the filter needs, pushed in (STYLE.md 2). Noise densities are continuous
    (per sqrt(Hz)); a sensor sampled at f_s with per-sample standard deviation s has the
    density s / sqrt(f_s)."""

    gyro_noise: float = 1.0e-4  # rad/s/sqrt(Hz), angle random walk
    accel_noise: float = 1.5e-3  # m/s^2/sqrt(Hz), velocity random walk
    gyro_bias_rw: float = 2.0e-5  # rad/s^2/sqrt(Hz) (rad/s per sqrt(s))
    accel_bias_rw: float = 1.0e-4  # m/s^3/sqrt(Hz)
    current_estimate: bool = False  # add v_c (NED) to the state
    current_mu: float = 0.05  # 1/s, Gauss-Markov rate of v_c (paper's mu, eq. (16))
    current_sd: float = 0.3  # m/s, stationary standard deviation of each v_c axis
    gravity: float = GRAVITY
    # initial uncertainty (1 sigma)
    init_pos_sd: float = 0.01  # m, per axis (the start point defines the origin)
    init_vel_sd: float = 0.05  # m/s
    init_tilt_sd: float = math.radians(1.0)  # rad, roll and pitch
    init_heading_sd: float = math.radians(5.0)  # rad
    init_gyro_bias_sd: float = math.radians(0.2)  # rad/s
    init_accel_bias_sd: float = 0.03  # m/s^2
    align_tilt_sd: float = 2.0e-4  # rad, levelling noise of a static alignment besides the bias
    align_moving_tilt_sd: float = math.radians(1.0)  # rad, added to the alias's roll and
    # pitch variance when aligned in motion (the vehicle's own acceleration and turn)
    align_moving_vel_sd: float = 0.3  # m/s per axis, the velocity prior when aligned in
    # motion: a vehicle turned by the water drifts with it, at a current's speed
    align_origin_sd: float = 1.0e-3  # m, horizontal: the alignment's start defines the local
    # origin (p_ned's north and east), so only its depth, the sensor's to find, is uncertain
    # magnetometer: the Earth field at the site, in the units of the samples
    mag_declination: float = 0.0  # rad, east of true north positive
    mag_inclination: float = math.radians(60.0)  # rad, down positive
    mag_strength: float = 0.5  # field magnitude (e.g. gauss); <= 0: no magnitude check
    mag_strength_tol: float = 0.3  # relative deviation of |B| beyond which a sample is rejected
    mag_inclination_tol: float = math.radians(15.0)  # rad
    mag_heading_sd: float = 0.0  # rad, white heading noise added to the sensor's: an
    # allowance for soft iron or a compensation residue (the SITL simulates neither)
    dvl_offset_body: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m, DVL lever arm FRD
    dvl_max_speed: float = 5.0  # m/s, faster is absurd for this vehicle
    depth_min: float = -2.0  # m, shallower (above the surface) is absurd
    surface_sd: float = 0.1  # m, sd of a depth reading at the surface (update_depth)
    depth_max: float = 300.0  # m
    position_max: float = 1.0e5  # m from the origin
    gyro_max: float = 35.0  # rad/s (2000 deg/s, a MEMS full scale)
    accel_max: float = 160.0  # m/s^2 (16 g)
    imu_max_dt: float = 0.1  # s; a longer gap is propagated but counted
    # chi-square gates on the NIS, false-rejection probability 0.1 % for the degrees of freedom
    gate_depth: float = 10.83  # 1 dof
    gate_mag: float = 10.83  # 1 dof
    gate_dvl: float = 16.27  # 3 dof
    gate_position: float = 16.27  # 3 dof
    gate_odometry: float = 27.88  # 9 dof
    # velocity reset (as EKF3 resets its velocity when aiding resumes after a timeout): after
    # this long without a velocity fused, two DVL reports in a row that the gate refuses but
    # agree with each other (within vel_reset_agree, at most vel_reset_gap apart) replace the
    # dead-reckoned velocity: its prior (and its correlations) is dropped, the report fused
    vel_reset_after: float = 5.0  # s
    vel_reset_gap: float = 1.0  # s
    vel_reset_agree: float = 0.2  # m/s
    vel_reset_sd: float = 10.0  # m/s, the prior the reset fuses against (~ none)
    # position reset (as EKF3 resets its position to a position source when that aiding
    # starts, and after it has been refused too long): the first fix of a position source
    # (USBL, odometry) that the gate refuses replaces the dead-reckoned start (the alignment's
    # origin is an assumption: the vehicle may have drifted while it aligned); so do two
    # refused fixes in a row, after pos_reset_after without one fused, whose innovations
    # agree within pos_reset_agree at most pos_reset_gap apart. Odometry's velocity prior is
    # dropped with the position's (it measures both).
    pos_reset_after: float = 5.0  # s
    pos_reset_gap: float = 2.0  # s
    pos_reset_agree: float = 0.5  # m
    pos_reset_sd: float = 100.0  # m, the prior the reset fuses against (~ none)
    # latency
    history_s: float = 1.0  # s of checkpoints kept (>= the largest measurement latency)
    future_tol_s: float = 0.02  # s a time of validity may lie after the newest IMU sample
    # health
    conv_tilt_sd: float = math.radians(2.0)  # rad
    conv_heading_sd: float = math.radians(5.0)  # rad
    conv_vel_sd: float = 0.1  # m/s
    conv_depth_sd: float = 0.1  # m

    def __post_init__(self) -> None:
        for name in ("gyro_noise", "accel_noise", "gyro_bias_rw", "accel_bias_rw",
                     "history_s", "gravity"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")


@dataclass
class Result:
    """What an update did: fused or not, why, and its normalised innovation squared."""

    accepted: bool
    reason: str  # "fused", "gated", "non-finite", "out-of-range", "zero-velocity", ...
    nis: float = math.nan  # y^T S^-1 y (chi-square with dim(y) dof when consistent)
    test_ratio: float = math.nan  # nis / gate: > 1 is gated (EKF_STATUS_REPORT's ratios)


@dataclass
class Counters:
    """Per kind: fused and rejected counts, rejected by reason."""

    fused: dict[Kind, int] = field(default_factory=dict)
    rejected: dict[Kind, dict[str, int]] = field(default_factory=dict)

    def add(self, kind: Kind, r: Result) -> None:
        if r.accepted:
            self.fused[kind] = self.fused.get(kind, 0) + 1
        else:
            d = self.rejected.setdefault(kind, {})
            d[r.reason] = d.get(r.reason, 0) + 1

    def rejected_total(self, kind: Kind) -> int:
        return sum(self.rejected.get(kind, {}).values())


# ---------------------------------------------------------------- compiled propagation
@njit
def _quat_mul(a0: float, a1: float, a2: float, a3: float, b0: float, b1: float, b2: float,
              b3: float) -> tuple[float, float, float, float]:
    """Hamilton product a * b, (w, x, y, z)."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit
def _quat_exp(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """Unit quaternion of the rotation vector r (rad)."""
    a = math.sqrt(rx * rx + ry * ry + rz * rz)
    if a < 1e-12:
        return (1.0, 0.5 * rx, 0.5 * ry, 0.5 * rz)
    s = math.sin(0.5 * a) / a
    return (math.cos(0.5 * a), s * rx, s * ry, s * rz)


@njit
def _rot(q0: float, q1: float, q2: float, q3: float, R: Arr) -> None:
    """R(q) body -> NED into R (3, 3)."""
    R[0, 0] = 1 - 2 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1 - 2 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1 - 2 * (q1 * q1 + q2 * q2)


@njit
def propagate(x: Arr, P: Arr, gyro: Arr, accel: Arr, dt: float, c: Arr, n: int,
              xo: Arr, Po: Arr) -> None:
    """One IMU step over dt with the sample held (it is the sensor's mean over its period):
    nominal kinematics and the error covariance Po = F P F^T + Q_d, F = I + A dt.

    c = [g, q_a, q_g, q_bg, q_ba, mu_c, q_c] (q_* continuous noise variances, 1/Hz units).
    Attitude: q+ = q (x) exp((w - b_g) dt); the specific force is rotated with the mid-step
    attitude (second order in the rotation over the step)."""
    g = c[0]
    w0, w1, w2 = gyro[0] - x[BG_], gyro[1] - x[BG_ + 1], gyro[2] - x[BG_ + 2]
    f0, f1, f2 = accel[0] - x[BA_], accel[1] - x[BA_ + 1], accel[2] - x[BA_ + 2]
    q0, q1, q2, q3 = x[Q_], x[Q_ + 1], x[Q_ + 2], x[Q_ + 3]
    h0, h1, h2, h3 = _quat_exp(0.5 * w0 * dt, 0.5 * w1 * dt, 0.5 * w2 * dt)
    m0, m1, m2, m3 = _quat_mul(q0, q1, q2, q3, h0, h1, h2, h3)
    R = np.empty((3, 3))
    _rot(m0, m1, m2, m3, R)
    a0 = R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2
    a1 = R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2
    a2 = R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2
    acc = (a0, a1, a2 + g)
    for i in range(3):
        xo[P_ + i] = x[P_ + i] + x[V_ + i] * dt + 0.5 * acc[i] * dt * dt
        xo[V_ + i] = x[V_ + i] + acc[i] * dt
    e0, e1, e2, e3 = _quat_exp(w0 * dt, w1 * dt, w2 * dt)
    r0, r1, r2, r3 = _quat_mul(q0, q1, q2, q3, e0, e1, e2, e3)
    nq = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    xo[Q_], xo[Q_ + 1], xo[Q_ + 2], xo[Q_ + 3] = r0 / nq, r1 / nq, r2 / nq, r3 / nq
    for i in range(BG_, x.shape[0]):
        xo[i] = x[i]
    mu = c[5]
    if n > 15:
        for i in range(VC_, VC_ + 3):
            xo[i] = x[i] * (1.0 - mu * dt)
    # F = I + A dt (sparse): dp' = dv; dv' = -[a]x dth - R db_a; dth' = -R db_g;
    # dvc' = -mu dvc
    F = np.zeros((n, n))
    for i in range(n):
        F[i, i] = 1.0
    for i in range(3):
        F[DP + i, DV + i] = dt
        for j in range(3):
            F[DV + i, DBA + j] = -R[i, j] * dt
            F[DT + i, DBG + j] = -R[i, j] * dt
    # -[a]x with a = R f (no gravity)
    F[DV, DT + 1], F[DV, DT + 2] = a2 * dt, -a1 * dt
    F[DV + 1, DT], F[DV + 1, DT + 2] = -a2 * dt, a0 * dt
    F[DV + 2, DT], F[DV + 2, DT + 1] = a1 * dt, -a0 * dt
    if n > 15:
        for i in range(3):
            F[DVC + i, DVC + i] = 1.0 - mu * dt
    # FP = F P (F has at most 7 non-zeros a row: loop over them only)
    FP = np.empty((n, n))
    for i in range(n):
        for k in range(n):
            s = 0.0
            for j in range(n):
                fij = F[i, j]
                if fij != 0.0:
                    s += fij * P[j, k]
            FP[i, k] = s
    for i in range(n):
        for k in range(i, n):
            s = 0.0
            for j in range(n):
                fkj = F[k, j]
                if fkj != 0.0:
                    s += FP[i, j] * fkj
            Po[i, k] = s
            Po[k, i] = s
    # Q_d = G Q_c G^T dt with isotropic white noise: R sigma^2 I R^T = sigma^2 I
    for i in range(3):
        Po[DV + i, DV + i] += c[1] * dt
        Po[DT + i, DT + i] += c[2] * dt
        Po[DBG + i, DBG + i] += c[3] * dt
        Po[DBA + i, DBA + i] += c[4] * dt
        if n > 15:
            Po[DVC + i, DVC + i] += c[6] * dt


@njit
def imu_check(t: float, gyro: Arr, accel: Arr, gyro_max: float, accel_max: float) -> int:
    """0 a usable IMU sample, 1 non-finite, 2 out of range."""
    if not math.isfinite(t):
        return 1
    bad = 0
    for i in range(3):
        if not (math.isfinite(gyro[i]) and math.isfinite(accel[i])):
            return 1
        if abs(gyro[i]) > gyro_max or abs(accel[i]) > accel_max:
            bad = 2
    return bad


@njit
def kalman_update(x: Arr, P: Arr, H: Arr, y: Arr, Rm: Arr, frozen: Arr, gate: float,
                  n: int) -> float:
    """The ESKF measurement update in place, unless the NIS y^T S^-1 y exceeds ``gate``
    (gate <= 0: no gate): K = P H^T S^-1, S = H P H^T + R, with the rows of K where
    ``frozen`` is non-zero set to zero (a Schmidt update: Joseph form, valid for any gain;
    otherwise P - K S K^T); the error dx = K y injected into the nominal state (attitude
    q <- exp(dtheta) (x) q, global error) and the covariance reset G P G^T, G = I +
    [dtheta / 2]x on the attitude block. Returns the NIS (NaN if S is singular)."""
    m = y.shape[0]
    PHt = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(n):
                hk = H[j, k]
                if hk != 0.0:
                    acc += P[i, k] * hk
            PHt[i, j] = acc
    # S and its inverse by Gauss-Jordan with partial pivoting (m <= 9)
    A = np.zeros((m, 2 * m))
    for i in range(m):
        for j in range(m):
            acc = Rm[i, j]
            for k in range(n):
                hk = H[i, k]
                if hk != 0.0:
                    acc += hk * PHt[k, j]
            A[i, j] = acc
        A[i, m + i] = 1.0
    for c in range(m):
        piv = c
        for r in range(c + 1, m):
            if abs(A[r, c]) > abs(A[piv, c]):
                piv = r
        if not abs(A[piv, c]) > 1e-300:
            return math.nan
        if piv != c:
            for j in range(2 * m):
                A[c, j], A[piv, j] = A[piv, j], A[c, j]
        d = A[c, c]
        for j in range(2 * m):
            A[c, j] /= d
        for r in range(m):
            if r != c:
                f = A[r, c]
                if f != 0.0:
                    for j in range(2 * m):
                        A[r, j] -= f * A[c, j]
    Si = A[:, m:]
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += y[i] * Si[i, j] * y[j]
    if gate > 0.0 and not nis <= gate:
        return nis
    K = np.zeros((n, m))
    for i in range(n):
        if frozen[i] == 0.0:
            for j in range(m):
                acc = 0.0
                for k in range(m):
                    acc += PHt[i, k] * Si[k, j]
                K[i, j] = acc
    any_frozen = False
    for i in range(n):
        if frozen[i] != 0.0:
            any_frozen = True
    Pn = np.empty((n, n))
    if not any_frozen:
        for i in range(n):
            for j in range(n):
                acc = P[i, j]
                for k in range(m):
                    acc -= K[i, k] * PHt[j, k]
                Pn[i, j] = acc
    else:
        IKH = np.zeros((n, n))
        for i in range(n):
            IKH[i, i] = 1.0
            for j in range(n):
                acc = 0.0
                for k in range(m):
                    acc += K[i, k] * H[k, j]
                IKH[i, j] -= acc
        T = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    a = IKH[i, k]
                    if a != 0.0:
                        acc += a * P[k, j]
                T[i, j] = acc
        KR = np.zeros((n, m))
        for i in range(n):
            for j in range(m):
                acc = 0.0
                for k in range(m):
                    acc += K[i, k] * Rm[k, j]
                KR[i, j] = acc
        for i in range(n):
            for j in range(n):
                acc = 0.0
                for k in range(n):
                    a = IKH[j, k]
                    if a != 0.0:
                        acc += T[i, k] * a
                for k in range(m):
                    acc += KR[i, k] * K[j, k]
                Pn[i, j] = acc
    dx = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for k in range(m):
            acc += K[i, k] * y[k]
        dx[i] = acc
    for i in range(3):
        x[P_ + i] += dx[DP + i]
        x[V_ + i] += dx[DV + i]
        x[BG_ + i] += dx[DBG + i]
        x[BA_ + i] += dx[DBA + i]
        if n > 15:
            x[VC_ + i] += dx[DVC + i]
    e0, e1, e2, e3 = _quat_exp(dx[DT], dx[DT + 1], dx[DT + 2])
    r0, r1, r2, r3 = _quat_mul(e0, e1, e2, e3, x[Q_], x[Q_ + 1], x[Q_ + 2], x[Q_ + 3])
    nq = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    x[Q_], x[Q_ + 1], x[Q_ + 2], x[Q_ + 3] = r0 / nq, r1 / nq, r2 / nq, r3 / nq
    # reset: G = I + [dtheta/2]x on the attitude block, Pn <- G Pn G^T
    hx, hy, hz = 0.5 * dx[DT], 0.5 * dx[DT + 1], 0.5 * dx[DT + 2]
    Gb = np.array([[1.0, -hz, hy], [hz, 1.0, -hx], [-hy, hx, 1.0]])
    rows = np.empty((3, n))
    for i in range(3):
        for j in range(n):
            rows[i, j] = (Gb[i, 0] * Pn[DT, j] + Gb[i, 1] * Pn[DT + 1, j]
                          + Gb[i, 2] * Pn[DT + 2, j])
    for i in range(3):
        for j in range(n):
            Pn[DT + i, j] = rows[i, j]
    cols = np.empty((n, 3))
    for i in range(n):
        for j in range(3):
            cols[i, j] = (Pn[i, DT] * Gb[j, 0] + Pn[i, DT + 1] * Gb[j, 1]
                          + Pn[i, DT + 2] * Gb[j, 2])
    for i in range(n):
        for j in range(3):
            Pn[i, DT + j] = cols[i, j]
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * (Pn[i, j] + Pn[j, i])
            P[i, j] = v
            P[j, i] = v
    return nis


# ---------------------------------------------------------------- small helpers
def skew(a: Arr) -> Arr:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation(q: Arr) -> Arr:
    """R(q) body -> NED of a (w, x, y, z) quaternion."""
    R = np.empty((3, 3))
    _rot(float(q[0]), float(q[1]), float(q[2]), float(q[3]), R)
    return R


def quat_mul(a: Arr, b: Arr) -> Arr:
    return np.array(_quat_mul(*(float(v) for v in a), *(float(v) for v in b)))


def quat_exp(r: Arr) -> Arr:
    return np.array(_quat_exp(float(r[0]), float(r[1]), float(r[2])))


def quat_log(q: Arr) -> Arr:
    """Rotation vector of a unit quaternion (shortest way)."""
    w = float(q[0])
    v = np.asarray(q[1:4], dtype=float)
    if w < 0.0:
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(s, w) * v / s


def euler_of(R: Arr) -> tuple[float, float, float]:
    """zyx Euler angles (phi, theta, psi) of R, eq. (4)."""
    return (math.atan2(R[2, 1], R[2, 2]), math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]))


def quat_from_euler(phi: float, theta: float, psi: float) -> Arr:
    """(w, x, y, z) of zyx Euler angles (``attitude.quaternion_from_euler``'s, reordered)."""
    x, y, z, w = quaternion_from_euler(phi, theta, psi)
    return np.array([w, x, y, z])


def _finite(*arrays: object) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a, dtype=float)))) for a in arrays)


def _pos_def(C: Arr) -> bool:
    if not np.allclose(C, C.T, rtol=1e-9, atol=1e-15):
        return False
    try:
        np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        return False
    return True


def _euler_jacobian(R: Arr) -> Arr:
    """d(phi, theta, psi) / d(dtheta) for the global attitude error: T(Theta) R^T, with T the
    Euler-rate matrix (Fossen 2011 eq. (2.28)), column by column ``dynamics.euler_rates``."""
    eta = np.zeros(6)
    eta[3:] = euler_of(R)
    tr = dynamics.trig(eta)
    M = np.empty((3, 3))
    for j in range(3):
        M[:, j] = dynamics.euler_rates(tr, float(R[j, 0]), float(R[j, 1]), float(R[j, 2]))
    return M


def euler_to_rotation_cov(R: Arr, C_euler: Arr) -> Arr:
    """The covariance of the global attitude error (a small rotation vector in NED) from one
    of (roll, pitch, yaw), as MAVLink ODOMETRY's pose_covariance gives it: dtheta = R T^-1
    d(phi, theta, psi), the inverse of _euler_jacobian in closed form (dynamics.J_inv_mul's
    T^-1: no singularity at theta = +-90 deg). Level, the two are the same; at 50 deg of
    pitch an isotropic Euler noise is up to 1.33 times larger along one axis."""
    eta = np.zeros(6)
    eta[3:] = euler_of(R)
    tr = dynamics.trig(eta)
    M = np.empty((3, 3))
    for i in range(3):
        e = np.zeros(6)
        e[3 + i] = 1.0
        M[:, i] = dynamics.J_inv_mul(tr, e)[3:]
    M = R @ M
    return M @ np.asarray(C_euler, dtype=float).reshape(3, 3) @ M.T


def still_gyro_bias(gyro: Arr, tol: float, bias_sd: float) -> tuple[Arr, Arr] | None:
    """The gyro bias from samples at rest, as ArduPilot calibrates its gyros at boot: the mean
    rate per axis, known to hypot(sample sd / sqrt(N), EARTH_RATE). None when the vehicle
    moved (a current turning it): the means of the window's two halves differ by more than
    tol on an axis, or the mean is beyond 5 turn-on sigmas (bias_sd) of zero. A steady turn
    passes the first test; a vehicle started turning is not aligned at rest anyway."""
    g = np.asarray(gyro, dtype=float).reshape(-1, 3)
    n = g.shape[0]
    if n < 4 or not _finite(g):
        return None
    h = n // 2
    mean = g.mean(axis=0)
    if (np.any(np.abs(g[:h].mean(axis=0) - g[h:].mean(axis=0)) > tol)
            or np.any(np.abs(mean) > 5.0 * bias_sd)):
        return None
    return mean, np.hypot(g.std(axis=0) / math.sqrt(n), EARTH_RATE)


def tilt_compensated_heading(field_body: Arr, phi: float, theta: float,
                             declination: float) -> tuple[float, float, float]:
    """(psi, horizontal field, inclination) of a magnetometer sample levelled with roll and
    pitch: m_h = R_y(theta) R_x(phi) m_b is the field in the heading frame, psi = D -
    atan2(m_h,y, m_h,x); inclination atan2(m_h,z, |m_h,xy|)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    mx, my, mz = float(field_body[0]), float(field_body[1]), float(field_body[2])
    # R_x(phi) then R_y(theta) (body -> heading frame)
    y1 = cf * my - sf * mz
    z1 = sf * my + cf * mz
    hx = ct * mx + st * z1
    hz = -st * mx + ct * z1
    bh = math.hypot(hx, y1)
    return wrap(declination - math.atan2(y1, hx)), bh, math.atan2(hz, bh)


# ---------------------------------------------------------------- the filter
_MAG_FROZEN = np.array([DT, DT + 1, DBA, DBA + 1, DBA + 2])
# the first velocity after a start in motion moves only the velocity and the position
_VEL_INIT_FROZEN = np.array([DT, DT + 1, DT + 2, DBG, DBG + 1, DBG + 2, DBA, DBA + 1, DBA + 2])


@dataclass
class _Meas:
    kind: Kind
    t_valid: float
    z: Arr
    Rm: Arr
    accepted: bool = True
    reset: tuple[int, ...] = ()  # a reset: these blocks' priors dropped before it is fused
    velocity_init: bool = False  # the first velocity after a start in motion (Schmidt)


class Estimator:
    """The ESKF. ``predict`` once per IMU sample, ``update_*`` per measurement with its time of
    validity, ``align`` (or ``initialise``) first. Read the estimate with ``position_ned``,
    ``velocity_ned``, ``velocity_body``, ``quaternion_xyzw``, ``euler``, ``sd()``; health with
    ``converged``, ``test_ratios``, ``time_since_velocity_aiding``, ``counters``."""

    def __init__(self, s: EstimatorSettings, imu_rate_hz: float = 200.0) -> None:
        self.s = s
        self.n = 18 if s.current_estimate else 15
        self.nx = 19 if s.current_estimate else 16
        self.N = max(4, int(math.ceil(s.history_s * imu_rate_hz)) + 2)
        self._T = np.full(self.N, -math.inf)
        self._X = np.zeros((self.N, self.nx))
        self._P = np.zeros((self.N, self.n, self.n))
        self._imu = np.zeros((self.N, 6))
        self._k = -1  # absolute index of the newest checkpoint
        self._meas: dict[int, list[_Meas]] = {}
        self._c = np.array([s.gravity, s.accel_noise ** 2, s.gyro_noise ** 2,
                            s.gyro_bias_rw ** 2, s.accel_bias_rw ** 2, s.current_mu,
                            2.0 * s.current_mu * s.current_sd ** 2])
        self._lever = np.array(s.dvl_offset_body, dtype=float)
        ci = math.cos(s.mag_inclination)
        self._field_ned = np.array([ci * math.cos(s.mag_declination),
                                    ci * math.sin(s.mag_declination),
                                    math.sin(s.mag_inclination)])  # the site's field, unit
        self._gates = {Kind.DEPTH: s.gate_depth, Kind.MAG: s.gate_mag, Kind.DVL: s.gate_dvl,
                       Kind.DVL_WATER: s.gate_dvl, Kind.POSITION: s.gate_position,
                       Kind.ODOMETRY: s.gate_odometry}
        self.counters = Counters()
        self.test_ratios: dict[Kind, float] = {}
        self.last_nis: dict[Kind, float] = {}
        self._last_vel_aid = -math.inf
        self._velocity_unknown = False  # aligned in motion, no velocity fused since
        self._refused_dvl: tuple[float, Arr] | None = None  # the last gated DVL report
        self.last_reset_gap = math.nan  # s without velocity aiding before the last reset
        self._last_pos_aid = -math.inf
        self._refused_pos: tuple[float, Arr] | None = None  # the last gated fix's innovation
        self._no_freeze = np.zeros(self.n)
        self._mag_freeze = np.zeros(self.n)
        self._mag_freeze[_MAG_FROZEN] = 1.0
        self._vel_init_freeze = np.zeros(self.n)
        self._vel_init_freeze[_VEL_INIT_FROZEN] = 1.0
        self.replayed_steps = 0
        # sd() of the newest state, computed once per filter update: _rev counts the changes
        # of x and P (initialise, align, predict, each measurement submitted), _sd_rev is the
        # _rev it was computed at
        self._rev = 0
        self._sd_rev = -1
        self._sd: dict[str, float] = {}

    # ------------------------------------------------------------ initialisation
    @property
    def initialised(self) -> bool:
        return self._k >= 0

    def initialise(self, t: float, p_ned: Arr, v_ned: Arr, quat_xyzw: Arr,
                   heading_sd: float | None = None) -> None:
        """Start at time t from a given state; biases zero, covariance from the settings."""
        s = self.s
        x = np.zeros(self.nx)
        x[P_:P_ + 3], x[V_:V_ + 3] = p_ned, v_ned
        qx, qy, qz, qw = (float(a) for a in quat_xyzw)
        nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        x[Q_:Q_ + 4] = np.array([qw, qx, qy, qz]) / nq
        d = np.zeros(self.n)
        d[DP:DP + 3] = s.init_pos_sd ** 2
        d[DV:DV + 3] = s.init_vel_sd ** 2
        d[DT:DT + 2] = s.init_tilt_sd ** 2
        d[DT + 2] = (s.init_heading_sd if heading_sd is None else heading_sd) ** 2
        d[DBG:DBG + 3] = s.init_gyro_bias_sd ** 2
        d[DBA:DBA + 3] = s.init_accel_bias_sd ** 2
        if self.n > 15:
            d[DVC:DVC + 3] = s.current_sd ** 2
        self._k = 0
        self._T[:] = -math.inf
        self._T[0] = t
        self._X[0] = x
        self._P[0] = np.diag(d)
        self._imu[0] = 0.0
        self._meas.clear()
        self._velocity_unknown = False
        self._rev += 1

    def align(self, t: float, accel_mean: Arr, field_mean: Arr | None = None,
              psi: float | None = None, p_ned: Arr | None = None,
              gyro_bias: tuple[Arr, Arr] | None = None,
              still: bool = True) -> tuple[float, float, float]:
        """Static alignment: roll and pitch from the mean specific force at rest
        (f = g [s theta, -c theta s phi, -c theta c phi]: phi = atan2(-f_y, -f_z), theta =
        atan2(f_x, |f_yz|)), heading from the tilt-compensated mean field, or given; the gyro
        bias and its sd per axis when the start was still (``still_gyro_bias``), else zero
        with the turn-on prior. ``still`` False (the gyros saw the vehicle turn): the mean
        specific force held the vehicle's own acceleration and turn, so roll and pitch get
        align_moving_tilt_sd on top of the bias's alias, and are not correlated with the
        bias (which a first attitude measurement would otherwise move by the whole tilt
        error), and its velocity is the water's, unknown to align_moving_vel_sd, not at rest
        to init_vel_sd (a DVL that locks after the dive would otherwise be gated against a
        drift the prior claims is not there). Returns (phi, theta, psi)."""
        f = np.asarray(accel_mean, dtype=float)
        if not _finite(f) or np.linalg.norm(f) < 0.5 * self.s.gravity:
            raise ValueError("alignment needs a finite specific force near 1 g")
        phi = math.atan2(-f[1], -f[2])
        theta = math.atan2(f[0], math.hypot(f[1], f[2]))
        heading_sd = None
        if psi is None:
            if field_mean is None or not _finite(field_mean):
                raise ValueError("alignment needs a heading or a magnetometer mean")
            psi = tilt_compensated_heading(np.asarray(field_mean, dtype=float), phi, theta,
                                           self.s.mag_declination)[0]
        else:
            heading_sd = math.radians(1.0)
        q = quat_from_euler(phi, theta, psi)
        self.initialise(t, np.zeros(3) if p_ned is None else np.asarray(p_ned, dtype=float),
                        np.zeros(3), np.array([q[1], q[2], q[3], q[0]]), heading_sd)
        # At rest the accelerometer bias is the tilt's alias: with the bias estimate 0, the
        # levelled specific force hides a bias error db_a as the tilt error
        # [dth_x, dth_y] = J db_a, J = (1/g) [[0, 1, 0], [-1, 0, 0]] R (from f = R^T (I -
        # [dth]x)(-g e_z) + b_a = R_hat^T (-g e_z)). So the prior is the bias's, mapped:
        # P_thth = J P_bb J^T + the levelling noise, P_thb = J P_bb (not independent, which
        # would claim the combination known better than either).
        s, P = self.s, self._P[0]
        J = (np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]) / s.gravity) @ rotation(q)
        Pbb = P[DBA:DBA + 3, DBA:DBA + 3]
        P[DT:DT + 2, DT:DT + 2] = J @ Pbb @ J.T + s.align_tilt_sd ** 2 * np.eye(2)
        if still:
            P[DT:DT + 2, DBA:DBA + 3] = J @ Pbb
            P[DBA:DBA + 3, DT:DT + 2] = (J @ Pbb).T
        else:
            P[DT:DT + 2, DT:DT + 2] += s.align_moving_tilt_sd ** 2 * np.eye(2)
            P[DV:DV + 3, DV:DV + 3] = s.align_moving_vel_sd ** 2 * np.eye(3)
        self._velocity_unknown = not still
        P[DP, DP] = P[DP + 1, DP + 1] = s.align_origin_sd ** 2
        if gyro_bias is not None:
            self._X[0][BG_:BG_ + 3] = gyro_bias[0]
            P[DBG:DBG + 3, DBG:DBG + 3] = np.diag(np.asarray(gyro_bias[1], dtype=float) ** 2)
        self._rev += 1
        return phi, theta, psi

    # ------------------------------------------------------------ ring buffer
    def _slot(self, k: int) -> int:
        return k % self.N

    @property
    def t(self) -> float:
        return float(self._T[self._slot(self._k)])

    @property
    def x(self) -> Arr:
        return self._X[self._slot(self._k)]

    @property
    def P(self) -> Arr:
        return self._P[self._slot(self._k)]

    def _oldest(self) -> int:
        return max(0, self._k - self.N + 2)

    # ------------------------------------------------------------ prediction
    def predict(self, t: float, gyro: Arr, accel: Arr) -> Result:
        """One IMU sample at time t: gyro rad/s and specific force m/s^2, body FRD, each the
        mean over the interval since the previous sample."""
        g = np.asarray(gyro, dtype=np.float64).reshape(3)
        f = np.asarray(accel, dtype=np.float64).reshape(3)
        check = imu_check(float(t), g, f, self.s.gyro_max, self.s.accel_max)
        if not self.initialised:
            r = Result(False, "not-initialised")
        elif check == 1:
            r = Result(False, "non-finite")
        elif check == 2:
            r = Result(False, "out-of-range")
        elif not t > self.t:
            r = Result(False, "time-not-increasing")
        else:
            r = Result(True, "fused" if t - self.t <= self.s.imu_max_dt else "gap")
            k = self._k + 1
            i, j = self._slot(self._k), self._slot(k)
            self._imu[j, :3], self._imu[j, 3:] = g, f
            propagate(self._X[i], self._P[i], self._imu[j, :3], self._imu[j, 3:],
                      t - float(self._T[i]), self._c, self.n, self._X[j], self._P[j])
            self._T[j] = t
            self._k = k
            self._rev += 1
            self._meas.pop(k - self.N + 1, None)
        if not r.accepted or r.reason == "gap":
            self.counters.add(Kind.IMU, Result(False, r.reason))
        return r

    def _step(self, k: int) -> None:
        """Re-propagate checkpoint k-1 -> k with the stored sample (replay)."""
        i, j = self._slot(k - 1), self._slot(k)
        propagate(self._X[i], self._P[i], self._imu[j, :3], self._imu[j, 3:],
                  float(self._T[j] - self._T[i]), self._c, self.n, self._X[j], self._P[j])
        self.replayed_steps += 1

    # ------------------------------------------------------------ measurement plumbing
    def _fusion_index(self, t_valid: float) -> int | str:
        """Absolute checkpoint index nearest to t_valid, or the reason it has none."""
        newest = self.t
        if t_valid > newest + self.s.future_tol_s:
            return "future"
        if t_valid >= newest:
            return self._k
        k0 = self._oldest()
        ks = np.arange(k0, self._k + 1)
        ts = self._T[ks % self.N]
        if t_valid < ts[0]:
            return "too-old"
        m = int(np.searchsorted(ts, t_valid))
        if m > 0 and t_valid - ts[m - 1] < ts[m] - t_valid:
            m -= 1
        return int(ks[m])

    def _submit(self, kind: Kind, t_valid: float, z: Arr, Rm: Arr) -> Result:
        where = self._fusion_index(t_valid)
        if isinstance(where, str):
            return self._count(kind, Result(False, where))
        k = where
        meas = _Meas(kind, t_valid, z, Rm)
        j = self._slot(k)
        self._rev += 1  # x and P of slot j (and, replayed, the newer ones) may change
        if kind == Kind.DVL and self._velocity_unknown:
            # the first DVL report after a start in motion: the velocity and, through their
            # correlation, the position take it; attitude and biases are held (a Schmidt
            # update). Fused into all, the correlations the IMU built through turns the
            # linear model only roughly follows moved roll and heading by more than their
            # prior (seed 1 under the paper's currents: roll 23 -> -18 mrad, its sd 5.6 after)
            meas.velocity_init = True
            r = self._fuse(meas, self._X[j], self._P[j], self._imu[j, :3], gate=False)
            r = Result(r.accepted, "velocity-init" if r.accepted else r.reason, r.nis,
                       r.test_ratio)
        else:
            r = self._fuse(meas, self._X[j], self._P[j], self._imu[j, :3], gate=True)
        if r.reason == "gated":
            reset = self._reset_due(meas, self._X[j])
            if reset:
                meas.reset = reset
                if DV in reset:
                    self.last_reset_gap = t_valid - self._last_vel_aid
                self._drop_priors(self._P[j], reset)
                got = self._fuse(meas, self._X[j], self._P[j], self._imu[j, :3], gate=False)
                why = "position-reset" if DP in reset else "velocity-reset"
                r = Result(got.accepted, why if got.accepted else got.reason, r.nis,
                           r.test_ratio)
        meas.accepted = r.accepted
        if r.accepted:
            self._meas.setdefault(k, []).append(meas)
            if k < self._k:
                self._replay(k + 1)
            if kind in (Kind.DVL, Kind.ODOMETRY, Kind.DVL_WATER):
                self._last_vel_aid = max(self._last_vel_aid, t_valid)
                self._velocity_unknown = False
            if kind in (Kind.POSITION, Kind.ODOMETRY):
                self._last_pos_aid = max(self._last_pos_aid, t_valid)
        return self._count(kind, r)

    def _replay(self, k_from: int) -> None:
        for k in range(k_from, self._k + 1):
            self._step(k)
            j = self._slot(k)
            for m in self._meas.get(k, ()):
                if m.reset:
                    self._drop_priors(self._P[j], m.reset)
                self._fuse(m, self._X[j], self._P[j], self._imu[j, :3], gate=False)

    def _velocity_reset_due(self, t_valid: float, z: Arr) -> bool:
        """Long without velocity aiding, and this refused DVL report agrees with the previous
        refused one: the dead-reckoned velocity is what is wrong, not the DVL."""
        s = self.s
        prev, self._refused_dvl = self._refused_dvl, (t_valid, z.copy())
        if t_valid - self._last_vel_aid <= s.vel_reset_after or prev is None:
            return False
        return bool(0.0 < t_valid - prev[0] <= s.vel_reset_gap
                    and float(np.linalg.norm(z - prev[1])) <= s.vel_reset_agree)

    def _reset_due(self, m: _Meas, x: Arr) -> tuple[int, ...]:
        """The blocks (DP, DV) whose priors a refused measurement replaces, if any."""
        if m.kind == Kind.DVL:
            return (DV,) if self._velocity_reset_due(m.t_valid, m.z) else ()
        if m.kind in (Kind.POSITION, Kind.ODOMETRY):
            drop = (DP, DV) if m.kind == Kind.ODOMETRY else (DP,)
            return drop if self._position_reset_due(m.t_valid, m.z[:3] - x[P_:P_ + 3]) else ()
        return ()

    def _position_reset_due(self, t_valid: float, innovation: Arr) -> bool:
        """The first fix of a position source, or long without one fused and this refused
        fix's innovation agrees with the previous refused one's: the dead-reckoned position is
        what is wrong, not the fixes."""
        s = self.s
        prev, self._refused_pos = self._refused_pos, (t_valid, innovation.copy())
        if self._last_pos_aid == -math.inf:
            return True
        if t_valid - self._last_pos_aid <= s.pos_reset_after or prev is None:
            return False
        return bool(0.0 < t_valid - prev[0] <= s.pos_reset_gap
                    and float(np.linalg.norm(innovation - prev[1])) <= s.pos_reset_agree)

    def _drop_priors(self, P: Arr, blocks: tuple[int, ...]) -> None:
        for b in blocks:
            sd = self.s.pos_reset_sd if b == DP else self.s.vel_reset_sd
            P[b:b + 3, :] = 0.0
            P[:, b:b + 3] = 0.0
            P[b:b + 3, b:b + 3] = np.eye(3) * sd ** 2

    def _count(self, kind: Kind, r: Result) -> Result:
        self.counters.add(kind, r)
        if math.isfinite(r.test_ratio):
            self.test_ratios[kind] = r.test_ratio
            self.last_nis[kind] = r.nis
        return r

    # ------------------------------------------------------------ measurement models
    def _model(self, m: _Meas, x: Arr, gyro: Arr) -> tuple[Arr, Arr, Arr | None]:
        """(innovation y, H, rows of K to zero or None) of a measurement at state x."""
        n = self.n
        kind = m.kind
        if kind == Kind.DEPTH:
            H = np.zeros((1, n))
            H[0, DP + 2] = 1.0
            return np.array([m.z[0] - x[P_ + 2]]), H, None
        R = rotation(x[Q_:Q_ + 4])
        if kind == Kind.MAG:
            # tilt-compensated heading psi_m = D - atan2(h_y, h_x), h = R_z(psi)^T R m_b the
            # field levelled with the estimated roll and pitch. The true field is
            # m_b = R^T (I - [dth]x) B, B = R m_b in NED, so h = R_z^T (B + [B]x dth) and
            # d psi_m / d dth = -(h_x d_y - h_y d_x) / |h_xy|^2 with d = R_z^T [B]x: 1 for the
            # heading, and the tilt terms (tan(inclination) large) that make the tilt error
            # part of the innovation's variance. H is taken at the site's field (the
            # settings' direction), not at the sample's: the sample's noise moves the tilt
            # terms by as much as it moves the innovation, and the product of the two,
            # through the tilt's correlations, is a bias of the second order in the noise.
            psi = math.atan2(R[1, 0], R[0, 0])
            cp, sp = math.cos(psi), math.sin(psi)
            Rz = np.array([[cp, -sp, 0.0], [sp, cp, 0.0], [0.0, 0.0, 1.0]])
            h = Rz.T @ (R @ m.z)
            hs = Rz.T @ self._field_ned
            d = Rz.T @ skew(self._field_ned)
            H = np.zeros((1, n))
            H[0, DT:DT + 3] = -(hs[0] * d[1] - hs[1] * d[0]) / (hs[0] ** 2 + hs[1] ** 2)
            psi_m = self.s.mag_declination - math.atan2(h[1], h[0])
            # heading only: no gain on roll and pitch, nor on the accelerometer bias (with
            # gravity the tilt's alias): a Schmidt (consider) update for those states
            return np.array([wrap(psi_m - psi)]), H, _MAG_FROZEN
        if kind == Kind.POSITION:
            H = np.zeros((3, n))
            H[:, DP:DP + 3] = np.eye(3)
            return m.z - x[P_:P_ + 3], H, None
        v = x[V_:V_ + 3]
        if kind in (Kind.DVL, Kind.DVL_WATER):
            vr = v - x[VC_:VC_ + 3] if kind == Kind.DVL_WATER else v
            w = gyro - x[BG_:BG_ + 3]
            h = R.T @ vr + np.cross(w, self._lever)
            if m.velocity_init:
                # the attitude's coupling linearised at the measured velocity, not at the
                # prior's (off by the whole drift): the second step of an iterated EKF, whose
                # first iterate is v = R (z - w x lever). At the prior's v ~ 0 the update
                # took the velocity's error after it, -[v]x dtheta (18-21 mm/s at 0.6 m/s
                # and 30 mrad of heading), for none, and the next report blamed it on the
                # tilt and the accelerometer bias (seed 18 under the paper's currents)
                vr = R @ (m.z - np.cross(w, self._lever))
            H = np.zeros((3, n))
            H[:, DV:DV + 3] = R.T
            H[:, DT:DT + 3] = R.T @ skew(vr)
            H[:, DBG:DBG + 3] = skew(self._lever)
            if kind == Kind.DVL_WATER:
                H[:, DVC:DVC + 3] = -R.T
            return m.z - h, H, None
        # odometry: position, attitude (rotation vector in NED), body velocity
        H = np.zeros((9, n))
        H[0:3, DP:DP + 3] = np.eye(3)
        H[3:6, DT:DT + 3] = np.eye(3)
        H[6:9, DV:DV + 3] = R.T
        H[6:9, DT:DT + 3] = R.T @ skew(v)
        q = x[Q_:Q_ + 4]
        q_inv = np.array([q[0], -q[1], -q[2], -q[3]])
        y = np.concatenate((m.z[0:3] - x[P_:P_ + 3], quat_log(quat_mul(m.z[3:7], q_inv)),
                            m.z[7:10] - R.T @ v))
        return y, H, None

    def _fuse(self, m: _Meas, x: Arr, P: Arr, gyro: Arr, gate: bool) -> Result:
        y, H, frozen = self._model(m, x, gyro)
        if m.velocity_init:
            mask = self._vel_init_freeze
        else:
            mask = self._no_freeze if frozen is None else self._mag_freeze
        g = self._gates[m.kind]
        nis = kalman_update(x, P, H, y, m.Rm, mask, g if gate else 0.0, self.n)
        if not math.isfinite(nis):
            return Result(False, "singular")
        ratio = nis / g
        if gate and not ratio <= 1.0:
            return Result(False, "gated", nis, ratio)
        return Result(True, "fused", nis, ratio)

    # ------------------------------------------------------------ public updates
    def _ready(self, kind: Kind, t_valid: float, *data: object) -> Result | None:
        if not self.initialised:
            return self._count(kind, Result(False, "not-initialised"))
        if not _finite(t_valid, *data):
            return self._count(kind, Result(False, "non-finite"))
        return None

    def update_depth(self, t_valid: float, depth_m: float, var: float) -> Result:
        """Depth below the surface (m, +down) of the sensor, variance m^2."""
        bad = self._ready(Kind.DEPTH, t_valid, depth_m, var)
        if bad:
            return bad
        if not (self.s.depth_min <= depth_m <= self.s.depth_max) or not var > 0.0:
            return self._count(Kind.DEPTH, Result(False, "out-of-range"))
        z = float(self.x[P_ + 2])
        if (depth_m <= 3.0 * math.sqrt(var)
                and z - depth_m <= 3.0 * math.sqrt(var + self.P[DP + 2, DP + 2])):
            # at the surface the sensor may read the air: "no deeper than this", not how far
            # above. Fused as a depth known to surface_sd (the height the port may stand out
            # of the water), unless it says the estimate is too deep beyond 3 sigma of the
            # innovation (then it is a depth as any other)
            var = max(var, self.s.surface_sd ** 2)
        return self._submit(Kind.DEPTH, t_valid, np.array([float(depth_m)]),
                            np.array([[float(var)]]))

    def update_dvl(self, t_valid: float, v_body: Arr, cov: Arr) -> Result:
        """DVL bottom-track velocity over ground (m/s) in the DVL (= body FRD) frame, 3x3
        covariance. (0, 0, 0) exactly is the A50's invalid report and is rejected."""
        return self._velocity(Kind.DVL, t_valid, v_body, cov)

    def update_dvl_water(self, t_valid: float, v_body: Arr, cov: Arr) -> Result:
        """DVL water-track velocity through the water (m/s, body FRD): observes v_c."""
        if self.n == 15:
            return self._count(Kind.DVL_WATER, Result(False, "no-current-state"))
        return self._velocity(Kind.DVL_WATER, t_valid, v_body, cov)

    def _velocity(self, kind: Kind, t_valid: float, v_body: Arr, cov: Arr) -> Result:
        bad = self._ready(kind, t_valid, v_body, cov)
        if bad:
            return bad
        v = np.array(v_body, dtype=float).reshape(3)
        C = np.array(cov, dtype=float).reshape(3, 3)
        if v[0] == 0.0 and v[1] == 0.0 and v[2] == 0.0:
            return self._count(kind, Result(False, "zero-velocity"))
        if float(np.linalg.norm(v)) > self.s.dvl_max_speed or not _pos_def(C):
            return self._count(kind, Result(False, "out-of-range"))
        return self._submit(kind, t_valid, v, C)

    def update_mag(self, t_valid: float, field_body: Arr, var: float) -> Result:
        """Magnetometer sample (body FRD, the settings' units), variance of each component.
        Heading only: the heading noise is var / B_h^2 + mag_heading_sd^2."""
        bad = self._ready(Kind.MAG, t_valid, field_body, var)
        if bad:
            return bad
        m = np.array(field_body, dtype=float).reshape(3)
        s = self.s
        norm = float(np.linalg.norm(m))
        if not var > 0.0 or norm == 0.0:
            return self._count(Kind.MAG, Result(False, "out-of-range"))
        if s.mag_strength > 0.0 and abs(norm / s.mag_strength - 1.0) > s.mag_strength_tol:
            return self._count(Kind.MAG, Result(False, "field-anomaly"))
        phi, theta, _ = euler_of(rotation(self.x[Q_:Q_ + 4]))
        _, bh, incl = tilt_compensated_heading(m, phi, theta, s.mag_declination)
        if abs(incl - s.mag_inclination) > s.mag_inclination_tol or bh <= 0.0:
            return self._count(Kind.MAG, Result(False, "field-anomaly"))
        Rm = np.array([[var / bh ** 2 + s.mag_heading_sd ** 2]])
        return self._submit(Kind.MAG, t_valid, m, Rm)

    def update_position(self, t_valid: float, ned: Arr, cov: Arr) -> Result:
        """Position fix NED (m) from the origin, 3x3 covariance (USBL)."""
        bad = self._ready(Kind.POSITION, t_valid, ned, cov)
        if bad:
            return bad
        z = np.array(ned, dtype=float).reshape(3)
        C = np.array(cov, dtype=float).reshape(3, 3)
        if float(np.max(np.abs(z))) > self.s.position_max or not _pos_def(C):
            return self._count(Kind.POSITION, Result(False, "out-of-range"))
        return self._submit(Kind.POSITION, t_valid, z, C)

    def update_odometry(self, t_valid: float, pos_ned: Arr, quat_xyzw: Arr, vel_body: Arr,
                        pos_cov: Arr, att_cov: Arr, vel_cov: Arr) -> Result:
        """External odometry (motion capture, VIO): position NED, attitude body -> NED
        (x, y, z, w), body velocity; covariances 3x3 each, att_cov that of (roll, pitch, yaw)
        as MAVLink gives it (mapped to the rotation vector's, ``euler_to_rotation_cov``)."""
        bad = self._ready(Kind.ODOMETRY, t_valid, pos_ned, quat_xyzw, vel_body, pos_cov,
                          att_cov, vel_cov)
        if bad:
            return bad
        qx, qy, qz, qw = (float(a) for a in np.asarray(quat_xyzw).reshape(4))
        nq = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        Rm = np.zeros((9, 9))
        if nq > 0.0:
            att_cov = euler_to_rotation_cov(rotation(np.array([qw, qx, qy, qz]) / nq), att_cov)
        for i, C in enumerate((pos_cov, att_cov, vel_cov)):
            Rm[3 * i:3 * i + 3, 3 * i:3 * i + 3] = np.asarray(C, dtype=float).reshape(3, 3)
        p = np.asarray(pos_ned, dtype=float).reshape(3)
        v = np.asarray(vel_body, dtype=float).reshape(3)
        if (abs(nq - 1.0) > 0.1 or float(np.max(np.abs(p))) > self.s.position_max
                or float(np.linalg.norm(v)) > self.s.dvl_max_speed or not _pos_def(Rm)):
            return self._count(Kind.ODOMETRY, Result(False, "out-of-range"))
        z = np.concatenate((p, np.array([qw, qx, qy, qz]) / nq, v))
        return self._submit(Kind.ODOMETRY, t_valid, z, Rm)

    # ------------------------------------------------------------ outputs
    def position_ned(self) -> Arr:
        return self.x[P_:P_ + 3].copy()

    def velocity_ned(self) -> Arr:
        return self.x[V_:V_ + 3].copy()

    def rotation(self) -> Arr:
        return rotation(self.x[Q_:Q_ + 4])

    def velocity_body(self) -> Arr:
        """nu_1 = (u, v, w) = R^T v over ground (the controller's body velocities)."""
        return self.rotation().T @ self.x[V_:V_ + 3]

    def angular_rate_body(self) -> Arr:
        """nu_2 = (p, q, r): the newest gyro sample less the estimated bias."""
        return self._imu[self._slot(self._k), :3] - self.x[BG_:BG_ + 3]

    def quaternion_xyzw(self) -> Arr:
        q = self.x[Q_:Q_ + 4]
        return np.array([q[1], q[2], q[3], q[0]])

    def euler(self) -> tuple[float, float, float]:
        return euler_of(self.rotation())

    def gyro_bias(self) -> Arr:
        return self.x[BG_:BG_ + 3].copy()

    def accel_bias(self) -> Arr:
        return self.x[BA_:BA_ + 3].copy()

    def current_ned(self) -> Arr:
        return self.x[VC_:VC_ + 3].copy() if self.n > 15 else np.zeros(3)

    def sd(self) -> dict[str, float]:
        """Standard deviations of the log columns: sd_x, sd_y, sd_z (NED), sd_phi, sd_theta,
        sd_psi (zyx Euler, through T(Theta) R^T), sd_u, sd_v, sd_w (body: the Jacobian of
        R^T v over dv and dtheta, [R^T, R^T [v]x]). Computed once per filter update (a status
        snapshot asks several times)."""
        if self._sd_rev != self._rev:
            self._sd = self._sd_of_state()
            self._sd_rev = self._rev
        return dict(self._sd)

    def _sd_of_state(self) -> dict[str, float]:
        P = self.P
        R = self.rotation()
        Je = _euler_jacobian(R)
        Pe = Je @ P[DT:DT + 3, DT:DT + 3] @ Je.T
        J = np.hstack((R.T, R.T @ skew(self.x[V_:V_ + 3])))
        Pb = J @ P[DV:DT + 3, DV:DT + 3] @ J.T
        d = np.sqrt(np.concatenate((np.diag(P)[DP:DP + 3], np.diag(Pe), np.diag(Pb))))
        names = ("sd_x", "sd_y", "sd_z", "sd_phi", "sd_theta", "sd_psi", "sd_u", "sd_v", "sd_w")
        return {k: float(v) for k, v in zip(names, d, strict=True)}

    def time_since_velocity_aiding(self) -> float:
        """Seconds from the newest fused velocity (DVL, odometry) validity to now; inf if
        none was ever fused."""
        return self.t - self._last_vel_aid if self.initialised else math.inf

    def converged(self) -> bool:
        """Tilt, heading, velocity and depth uncertainties all under the settings' limits."""
        if not self.initialised:
            return False
        s = self.s
        d = self.sd()
        speed_sd = max(d["sd_u"], d["sd_v"], d["sd_w"])
        return bool(max(d["sd_phi"], d["sd_theta"]) < s.conv_tilt_sd
                    and d["sd_psi"] < s.conv_heading_sd and speed_sd < s.conv_vel_sd
                    and d["sd_z"] < s.conv_depth_sd and np.all(np.isfinite(self.P)))

    def status_ratios(self) -> dict[str, float]:
        """EKF_STATUS_REPORT's innovation test ratios (nis / gate of the newest of each kind:
        velocity from DVL or odometry, pos_horiz from fixes, pos_vert from depth, compass)."""
        r = self.test_ratios
        vel = max(r.get(Kind.DVL, 0.0), r.get(Kind.ODOMETRY, 0.0))
        return {"velocity": vel, "pos_horiz": r.get(Kind.POSITION, 0.0),
                "pos_vert": r.get(Kind.DEPTH, 0.0), "compass": r.get(Kind.MAG, 0.0)}


# ---------------------------------------------------------------- the controller's output
@dataclass(frozen=True)
class OutputSettings:
    """The output predictor's time constants and integral gain (docs/estimator.md, "What the
    controller flies on")."""

    tau_s: float = 0.5  # s, time constant over which a measurement's correction is applied
    rate_cutoff_hz: float = 10.0  # Hz, first-order low-pass of the body rates (gyro noise)
    integral: float = 0.25  # k tau^2 of the integral action on e_p, e_v, e_th (0: none)

    def __post_init__(self) -> None:
        if not (self.tau_s > 0.0 and self.rate_cutoff_hz > 0.0 and self.integral >= 0.0):
            raise ValueError("tau_s and rate_cutoff_hz must be positive")


class OutputPredictor:
    """The state handed to the controller: the filter's estimate with each measurement's
    correction spread over ``tau_s`` instead of applied in one step, and body rates low-passed.
    The filter's own state is untouched (its covariance, gates and health are the filter's).

    The output is x_o = x ⊟ e: p_o = p - e_p, v_o = v - e_v, q_o = exp(-e_th) (x) q (a
    rotation in NED, as the filter's error), b_o = b - e_b. A fused measurement changes the
    filter's state (at the newest time, replay included) from x- to x+; e += x+ ⊟ x-, so the
    output does not move at that instant. Between measurements the output is what it would be
    if propagated with the same IMU samples from its own (lagging) biases and attitude, and
    pulled back to the filter with the rate 1/tau (the complementary filter of an output
    predictor, linearised in e):

        e_p' = e_v - e_p / tau
        e_v' = -[a]x e_th - R e_ba - e_v / tau      (a = R (f - b_a), gravity cancels)
        e_th' = -R e_bg - e_th / tau
        e_bg' = -e_bg / tau,  e_ba' = -e_ba / tau

    integrated per IMU sample with the decay exp(-dt / tau), plus an integral action on e_p,
    e_v and e_th: I' = e, e' -= k I, k = integral / tau^2 (0.25: the double root -1 / (2 tau),
    critically damped). A step Delta of the filter reaches the output as Delta (1 - (1 - t /
    (2 tau)) exp(-t / (2 tau))), whose largest change over one control step dt_c is Delta
    dt_c / tau, as with the proportional law alone; it overshoots by Delta / e^2 (13.5 %) at
    4 tau. What the integral buys: corrections that keep pulling the same way (a bias the
    filter learns slowly, so every update moves its velocity alike) leave the proportional
    law's output behind by their rate times tau, for as long as they last (measured in
    process on motion capture, 30-100 mm/s of velocity for 15 s); with the integral that lag
    goes to zero. The output has no lag on the motion itself (the IMU carries it), only on
    the corrections. The body rates given to the
    controller are (gyro - b_g,o) through a first-order low-pass of cutoff f_c (its white
    noise falls by sqrt(alpha / (2 - alpha)), alpha = dt / (dt + 1 / (2 pi f_c)); its lag is
    1 / (2 pi f_c), 16 ms at 10 Hz)."""

    def __init__(self, s: OutputSettings | None = None) -> None:
        self.s = s or OutputSettings()
        self.e = np.zeros(15)  # dp, dv, dth, db_g, db_a (the filter's error layout)
        self.i = np.zeros(9)  # integral of e_p, e_v, e_th (m s, m, rad s)
        self._rate: Arr | None = None  # low-passed gyro (rad/s, body), bias not removed

    def reset(self) -> None:
        self.e[:] = 0.0
        self.i[:] = 0.0
        self._rate = None

    def correct(self, x_before: Arr, x_after: Arr) -> None:
        """A measurement moved the filter's newest state from x_before to x_after."""
        d = np.empty(15)
        d[DP:DP + 3] = x_after[P_:P_ + 3] - x_before[P_:P_ + 3]
        d[DV:DV + 3] = x_after[V_:V_ + 3] - x_before[V_:V_ + 3]
        qb = x_before[Q_:Q_ + 4]
        d[DT:DT + 3] = quat_log(quat_mul(x_after[Q_:Q_ + 4],
                                         np.array([qb[0], -qb[1], -qb[2], -qb[3]])))
        d[DBG:DBA + 3] = x_after[BG_:BA_ + 3] - x_before[BG_:BA_ + 3]
        self.e += d

    def predict(self, dt: float, x: Arr, gyro: Arr, accel: Arr) -> None:
        """One IMU sample (the filter already propagated to x with it)."""
        if not dt > 0.0:
            return
        e, tau = self.e, self.s.tau_s
        R = rotation(x[Q_:Q_ + 4])
        a = R @ (accel - x[BA_:BA_ + 3])
        de_v = -np.cross(a, e[DT:DT + 3]) - R @ e[DBA:DBA + 3]
        de_th = -R @ e[DBG:DBG + 3]
        beta = math.exp(-dt / tau)
        e[DP:DP + 3] = beta * (e[DP:DP + 3] + e[DV:DV + 3] * dt)
        e[DV:DV + 3] = beta * (e[DV:DV + 3] + de_v * dt)
        e[DT:DT + 3] = beta * (e[DT:DT + 3] + de_th * dt)
        e[DBG:DBA + 3] *= beta
        if self.s.integral > 0.0:
            k = self.s.integral / (tau * tau)
            self.i += e[:9] * dt
            e[:9] -= k * self.i * dt
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * self.s.rate_cutoff_hz))
        g = np.asarray(gyro, dtype=float)
        self._rate = g.copy() if self._rate is None else self._rate + alpha * (g - self._rate)

    def state(self, x: Arr) -> tuple[Arr, Arr, Arr, Arr]:
        """(p NED, v NED, q (w, x, y, z), omega body) of the output."""
        e = self.e
        p = x[P_:P_ + 3] - e[DP:DP + 3]
        v = x[V_:V_ + 3] - e[DV:DV + 3]
        q = quat_mul(quat_exp(-e[DT:DT + 3]), x[Q_:Q_ + 4])
        q = q / np.linalg.norm(q)
        bg = x[BG_:BG_ + 3] - e[DBG:DBG + 3]
        rate = np.zeros(3) if self._rate is None else self._rate
        return p, v, q, rate - bg
