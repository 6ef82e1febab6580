"""Simulated navigation source: plant state -> uavcan.navigation.GlobalNavigationSolution.

Sample timestamp = simulation time (us). Position from the local NED origin (parameters
NAV_ORIGIN_*), height = origin height - z (MSL and ellipsoid alike: no geoid model), attitude as
the body-to-NED quaternion, body velocities and rates. Optional Gaussian noise (NAV_NOISE_*,
default 0) from a generator seeded with SIM_SEED (a stream separate from the currents).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.attitude import quaternion_from_euler
from autopilot.core.geodesy import Origin, geodetic_from_ned
from autopilot.core.model import Vec
from autopilot.links.dronecan.messages import GlobalNavigationSolution
from autopilot.vehicle.param_registry import ParamSet


def origin_from_params(p: ParamSet) -> Origin:
    return Origin.from_degrees(p["NAV_ORIGIN_LAT"], p["NAV_ORIGIN_LON"], p["NAV_ORIGIN_ALT"])


class NavSource:
    def __init__(self, params: ParamSet) -> None:
        self.origin = origin_from_params(params)
        self.sigma = np.array([params["NAV_NOISE_POS"]] * 3 + [params["NAV_NOISE_ATT"]] * 3
                              + [params["NAV_NOISE_VEL"]] * 3 + [params["NAV_NOISE_RATE"]] * 3)
        self.noisy = bool(self.sigma.any())
        self.rng = np.random.default_rng([int(params["SIM_SEED"]), 1])

    def solution(self, t: float, eta: Vec, nu: Vec) -> GlobalNavigationSolution:
        if self.noisy:
            noise = self.sigma * self.rng.standard_normal(12)
            eta, nu = eta + noise[:6], nu + noise[6:]
        lat, lon, h = geodetic_from_ned(self.origin, eta[0], eta[1], eta[2])
        return GlobalNavigationSolution(
            timestamp_us=int(round(t * 1e6)),
            longitude=lon,
            latitude=lat,
            height_ellipsoid=h,
            height_msl=h,
            height_agl=math.nan,
            height_baro=math.nan,
            qnh_hpa=math.nan,
            orientation_xyzw=quaternion_from_euler(eta[3], eta[4], eta[5]),
            linear_velocity_body=(float(nu[0]), float(nu[1]), float(nu[2])),
            angular_velocity_body=(float(nu[3]), float(nu[4]), float(nu[5])),
            linear_acceleration_body=(math.nan, math.nan, math.nan),
        )
