"""What the vehicle shows its links: one frozen snapshot per telemetry pass (``Vehicle.status``),
so telemetry reads the vehicle's state without reaching into it."""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.core.geodesy import Origin
from autopilot.core.reference import Reference
from autopilot.vehicle.modes import Mode


@dataclass(frozen=True, slots=True)
class NavStatus:
    """The onboard estimator's health (``nav_health.nav_status``)."""

    flags: int  # EKF_STATUS_REPORT's flags (MAVLink EKF_STATUS_FLAGS, as ArduPilot sets them)
    velocity_ratio: float  # innovation test ratios: innovation over its gate, > 1 = refused
    pos_horiz_ratio: float
    pos_vert_ratio: float
    compass_ratio: float
    pos_horiz_sd: float  # m, 1 sigma (hypot of sd_x and sd_y); NaN before alignment
    pos_vert_sd: float  # m, 1 sigma
    sensors: tuple[tuple[str, bool], ...]  # the sensors it uses (imu, mag, depth, dvl,
    # odometry, position) and whether each is healthy now
    attitude_ok: bool  # attitude, heading and depth converged (the AHRS)


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    t: float | None  # s, vehicle time of the latest navigation sample (None: none yet)
    mode: Mode
    armed: bool
    nav_ok: bool
    escs_ok: bool
    prearm_ok: bool  # arming would pass its checks now
    eta: tuple[float, ...] | None  # the latest navigation sample's pose and velocities
    nu: tuple[float, ...] | None
    ref: Reference | None  # the reference the controller tracks (copies)
    thrust: tuple[float, ...]  # N, the latest command, per thruster
    K1: tuple[float, ...] | None  # ANTSMC adaptive gain and sliding variable, per axis
    s: tuple[float, ...] | None
    home_ned: tuple[float, float, float]
    goal: tuple[float, float, float]  # where the vehicle is steering: the held or GUIDED
    # target, in AUTO the reference (which leads the vehicle along the leg)
    origin: Origin
    outputs: tuple[int, ...]  # us, accessory outputs 7-16 (0 = not driven)
    relays: tuple[bool | None, ...]  # per relay: on / off, None = not configured
    pilot: tuple[tuple[str, float], ...]  # ArduSub's named pilot values (CamTilt, ...)
    nav: NavStatus | None = None  # the onboard estimator's health; None: the INS solution
