"""Synthetic truth and sensors for the estimator's tests and benchmark.

Truth: the paper's helix (autopilot.core.reference, eq. (29) with ERRATA 11) as kinematics,
with a slow attitude wobble added (roll and pitch +-2 deg, heading +-10 deg) so that the
filter sees rotation, tilt and a turning heading; all derivatives analytic. Sensors with
known noise, drawn from one seeded generator:

* IMU at 200 Hz, each sample the truth at the interval's midpoint (the sensor's mean over its
  period), plus white noise (density / sqrt(dt)), a turn-on bias drawn from the filter's own
  prior (init_*_bias_sd) and a bias random walk (the settings' densities);
* depth at 10 Hz, sigma 1 cm; magnetometer at 50 Hz, each component sigma 0.005 G on a
  0.5 G field (inclination 60 deg, declination 5 deg), plus a white heading disturbance of
  mag_heading_sd about the vertical (0 by default since session 12; 1 deg before); DVL at
  5 Hz, sigma 1 cm/s per axis, latency 0.2 s; position fixes (when asked) at 1 Hz, sigma
  0.3 m, latency 0.5 s.

The filter's settings are the sensors' true noise (a matched filter), so consistency is the
claim under test. Events are delivered in the order of arrival (time of validity + latency).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autopilot.core.angles import wrap
from autopilot.core.estimator import (
    Estimator,
    EstimatorSettings,
    euler_of,
    quat_exp,
    quat_from_euler,
    quat_mul,
)
from autopilot.core.reference import paper_helix

Arr = np.ndarray

A_PHI, W_PHI = math.radians(2.0), 0.5
A_THETA, W_THETA = math.radians(2.0), 0.37
PSI0, A_PSI, W_PSI = math.radians(20.0), math.radians(10.0), 0.05
G = 9.80665
DECL, INCL, B0 = math.radians(5.0), math.radians(60.0), 0.5

SETTINGS = EstimatorSettings(mag_declination=DECL, mag_inclination=INCL, mag_strength=B0)


def euler_truth(t: float) -> tuple[Arr, Arr]:
    """(phi, theta, psi) and their rates."""
    e = np.array([A_PHI * math.sin(W_PHI * t), A_THETA * math.sin(W_THETA * t + 1.0),
                  PSI0 + A_PSI * math.sin(W_PSI * t)])
    ed = np.array([A_PHI * W_PHI * math.cos(W_PHI * t),
                   A_THETA * W_THETA * math.cos(W_THETA * t + 1.0),
                   A_PSI * W_PSI * math.cos(W_PSI * t)])
    return e, ed


def rot(phi: float, theta: float, psi: float) -> Arr:
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


@dataclass
class Truth:
    p: Arr
    v: Arr
    a: Arr
    euler: Arr
    R: Arr
    omega: Arr  # body rates

    @property
    def v_body(self) -> Arr:
        return self.R.T @ self.v

    @property
    def f_body(self) -> Arr:
        return self.R.T @ (self.a - np.array([0.0, 0.0, G]))


def truth(t: float) -> Truth:
    ref = paper_helix(t)
    e, ed = euler_truth(t)
    phi, theta, _ = e
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    # omega = T^-1(Theta) Theta_dot (Fossen 2011 eq. (2.29))
    omega = np.array([ed[0] - st * ed[2], cf * ed[1] + sf * ct * ed[2],
                      -sf * ed[1] + cf * ct * ed[2]])
    return Truth(ref.eta[:3].copy(), ref.eta_dot[:3].copy(), ref.eta_ddot[:3].copy(), e,
                 rot(*e), omega)


def field_ned() -> Arr:
    return B0 * np.array([math.cos(INCL) * math.cos(DECL), math.cos(INCL) * math.sin(DECL),
                          math.sin(INCL)])


@dataclass
class Scenario:
    seed: int
    duration: float = 100.0
    imu_dt: float = 0.005
    dvl_period: float = 0.2
    dvl_latency: float = 0.2
    dvl_sd: float = 0.01
    dvl_fuse_at_arrival: bool = False  # the wrong way, for the latency comparison
    dvl_off: tuple[float, float] = (math.inf, math.inf)  # [start, end) of a bottom-lock loss
    dvl_zero_at: tuple[float, ...] = ()  # times of (0, 0, 0) reports
    depth_period: float = 0.1
    depth_sd: float = 0.01
    mag_period: float = 0.02
    mag_sd: float = 0.005
    mag_offset_at: float = math.inf  # a hard-iron offset appears
    mag_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fix_period: float = math.inf  # position fixes off by default
    fix_sd: float = 0.3
    fix_latency: float = 0.5
    fix_outliers: dict[float, Arr] = field(default_factory=dict)  # t_valid -> added error
    odometry_period: float = math.inf  # motion capture ODOMETRY off by default
    odometry_sd: tuple[float, float, float] = (0.001, math.radians(0.2), 0.01)  # m, rad, m/s
    odometry_latency: float = 0.02
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s NED, constant water current
    water_track: bool = False  # the DVL also reports velocity through the water
    settings: EstimatorSettings = SETTINGS  # the sensors' noise (and the filter's, unless:)
    filter_settings: EstimatorSettings | None = None  # a filter tuned otherwise
    sample_period: float = 0.1  # logging


@dataclass
class Log:
    t: list[float] = field(default_factory=list)
    err: list[Arr] = field(default_factory=list)  # x, y, z, phi, theta, psi, u, v, w
    sd: list[Arr] = field(default_factory=list)
    results: list[tuple[float, str, object]] = field(default_factory=list)
    distance: float = 0.0

    def arrays(self) -> tuple[Arr, Arr, Arr]:
        return np.array(self.t), np.array(self.err), np.array(self.sd)


SD_KEYS = ("sd_x", "sd_y", "sd_z", "sd_phi", "sd_theta", "sd_psi", "sd_u", "sd_v", "sd_w")


def errors(est: Estimator, tr: Truth) -> Arr:
    phi, theta, psi = est.euler()
    e = np.empty(9)
    e[0:3] = est.position_ned() - tr.p
    e[3] = wrap(phi - tr.euler[0])
    e[4] = wrap(theta - tr.euler[1])
    e[5] = wrap(psi - tr.euler[2])
    e[6:9] = est.velocity_body() - tr.v_body
    return e


def start(sc: Scenario, rng: np.random.Generator) -> Estimator:
    """A filter started from the truth with an initial error drawn from its own prior."""
    s = sc.settings
    est = Estimator(sc.filter_settings or s, 1.0 / sc.imu_dt)
    tr = truth(0.0)
    e = tr.euler + rng.standard_normal(3) * np.array([s.init_tilt_sd, s.init_tilt_sd,
                                                      s.init_heading_sd])
    q = quat_from_euler(*e)
    est.initialise(0.0, tr.p + s.init_pos_sd * rng.standard_normal(3),
                   tr.v + s.init_vel_sd * rng.standard_normal(3),
                   np.array([q[1], q[2], q[3], q[0]]))
    return est


@dataclass(frozen=True)
class Call:
    """One filter call: ``Call("update_depth", (t, z, var))(est)``."""

    method: str
    args: tuple[object, ...]

    def __call__(self, est: Estimator) -> object:
        return getattr(est, self.method)(*self.args)


Event = tuple[str, float, Callable[[Estimator], object]]


def events(sc: Scenario, rng: np.random.Generator) -> list[Event]:
    """The flight as the filter sees it, in processing order: (kind, time now, call). Kinds:
    predict, depth, mag, dvl, fix, and 'log' (no filter call) at sample_period."""
    s = sc.settings
    dt = sc.imu_dt
    bg = s.init_gyro_bias_sd * rng.standard_normal(3)
    ba = s.init_accel_bias_sd * rng.standard_normal(3)
    sg, sa = s.gyro_noise / math.sqrt(dt), s.accel_noise / math.sqrt(dt)
    sbg, sba = s.gyro_bias_rw * math.sqrt(dt), s.accel_bias_rw * math.sqrt(dt)
    B = field_ned()
    out: list[Event] = []
    pending: list[tuple[float, int, str, Callable[[Estimator], object]]] = []
    n = int(round(sc.duration / dt))
    next_log = 0.0
    next_dvl, next_depth, next_mag, next_fix = (sc.dvl_period, sc.depth_period, sc.mag_period,
                                                sc.fix_period)
    next_odo = sc.odometry_period
    sp, sq, sv = sc.odometry_sd
    odo_cov = (sp ** 2 * np.eye(3), sq ** 2 * np.eye(3), sv ** 2 * np.eye(3))
    dvl_cov = sc.dvl_sd ** 2 * np.eye(3)
    fix_cov = sc.fix_sd ** 2 * np.eye(3)
    eps = 1e-9

    def deliver(t_arrival: float, kind: str, fn: Callable[[Estimator], object]) -> None:
        pending.append((t_arrival, len(out) + len(pending), kind, fn))

    for k in range(1, n + 1):
        t = k * dt
        mid = truth(t - 0.5 * dt)
        bg = bg + sbg * rng.standard_normal(3)
        ba = ba + sba * rng.standard_normal(3)
        gyro = mid.omega + bg + sg * rng.standard_normal(3)
        accel = mid.f_body + ba + sa * rng.standard_normal(3)
        out.append(("predict", t, Call("predict", (t, gyro, accel))))
        tr = truth(t)
        if t + eps >= next_depth:
            z = float(tr.p[2] + sc.depth_sd * rng.standard_normal())
            tv = next_depth
            deliver(t, "depth", Call("update_depth", (tv, z, sc.depth_sd ** 2)))
            next_depth += sc.depth_period
        if t + eps >= next_mag:
            Rz = rot(0.0, 0.0, s.mag_heading_sd * rng.standard_normal())
            m = tr.R.T @ (Rz @ B) + sc.mag_sd * rng.standard_normal(3)
            if t >= sc.mag_offset_at:
                m = m + np.array(sc.mag_offset)
            tv = next_mag
            deliver(t, "mag", Call("update_mag", (tv, m, sc.mag_sd ** 2)))
            next_mag += sc.mag_period
        if t + eps >= next_dvl:
            tv = next_dvl
            if not (sc.dvl_off[0] <= tv < sc.dvl_off[1]):
                vb = tr.v_body + sc.dvl_sd * rng.standard_normal(3)
                if any(abs(tv - tz) < 1e-6 for tz in sc.dvl_zero_at):
                    vb = np.zeros(3)
                arrival = tv + sc.dvl_latency
                stamp = arrival if sc.dvl_fuse_at_arrival else tv
                deliver(arrival, "dvl", Call("update_dvl", (stamp, vb, dvl_cov)))
                if sc.water_track:
                    vw = tr.R.T @ (tr.v - np.array(sc.current)) + sc.dvl_sd * rng.standard_normal(3)
                    deliver(arrival, "dvl_water", Call("update_dvl_water", (stamp, vw, dvl_cov)))
            next_dvl += sc.dvl_period
        if t + eps >= next_fix:
            tv = next_fix
            zf = tr.p + sc.fix_sd * rng.standard_normal(3)
            for to, extra in sc.fix_outliers.items():
                if abs(to - tv) < 1e-6:
                    zf = zf + extra
            deliver(tv + sc.fix_latency, "fix", Call("update_position", (tv, zf, fix_cov)))
            next_fix += sc.fix_period
        if t + eps >= next_odo:
            tv = next_odo
            qn = quat_exp(sq * rng.standard_normal(3))  # attitude noise: a rotation in NED
            q = quat_mul(qn, quat_from_euler(*tr.euler))
            po = tr.p + sp * rng.standard_normal(3)
            vo = tr.v_body + sv * rng.standard_normal(3)
            deliver(tv + sc.odometry_latency, "odometry",
                    Call("update_odometry", (tv, po, np.array([q[1], q[2], q[3], q[0]]), vo,
                                             *odo_cov)))
            next_odo += sc.odometry_period
        if pending:
            pending.sort(key=lambda p: (p[0], p[1]))
            while pending and pending[0][0] <= t + eps:
                _, _, kind, fn = pending.pop(0)
                out.append((kind, t, fn))
        if t + eps >= next_log:
            out.append(("log", t, Call("sd", ())))
            next_log += sc.sample_period
    return out


def record(sc: Scenario) -> tuple[Estimator, list[tuple[str, Callable[[Estimator], object]]]]:
    """A started filter and the filter calls of the flight (the benchmark's input)."""
    rng = np.random.default_rng(sc.seed)
    est = start(sc, rng)
    return est, [(k, fn) for k, _, fn in events(sc, rng) if k != "log"]


def run(sc: Scenario, hook: Callable[[Estimator, float], None] | None = None) -> Log:
    """Fly the scenario; returns the error and sd log at sample_period and every update's
    result. ``hook(est, t)`` runs after each event."""
    rng = np.random.default_rng(sc.seed)
    est = start(sc, rng)
    log = Log()
    last_t = 0.0
    for kind, t, fn in events(sc, rng):
        if kind == "log":
            tr = truth(t)
            log.t.append(t)
            log.err.append(errors(est, tr))
            d = est.sd()
            log.sd.append(np.array([d[k] for k in SD_KEYS]))
            continue
        r = fn(est)
        if kind == "predict":
            log.distance += float(np.linalg.norm(truth(t - 0.5 * (t - last_t)).v[:2])) * (
                t - last_t)
            last_t = t
        else:
            log.results.append((t, kind, r))
        if hook is not None:
            hook(est, t)
    return log


__all__ = ["Scenario", "Log", "run", "truth", "errors", "SETTINGS", "euler_of", "record", "Call"]
