"""GlobalNavigationSolution -> (t, eta, nu) in the local NED frame of the origin parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.core.attitude import euler_from_quaternion
from autopilot.core.geodesy import Origin, ned_from_geodetic
from autopilot.core.model import Vec
from autopilot.links.dronecan.messages import GlobalNavigationSolution


class BadNavigation(ValueError):
    pass


@dataclass(frozen=True, slots=True)
class NavSample:
    t: float  # s, the sample timestamp (simulation time in SITL)
    eta: Vec
    nu: Vec


def nav_sample(m: GlobalNavigationSolution, origin: Origin) -> NavSample:
    """Convert; raise BadNavigation for non-finite or degenerate fields."""
    values = (m.latitude, m.longitude, m.height_msl, *m.orientation_xyzw,
              *m.linear_velocity_body, *m.angular_velocity_body)
    if not all(math.isfinite(v) for v in values):
        raise BadNavigation("navigation solution has non-finite fields")
    x, y, z = ned_from_geodetic(origin, m.latitude, m.longitude, m.height_msl)
    try:
        phi, theta, psi = euler_from_quaternion(*m.orientation_xyzw)
    except ValueError as exc:
        raise BadNavigation(str(exc)) from None
    eta = np.array([x, y, z, phi, theta, psi])
    nu = np.array([*m.linear_velocity_body, *m.angular_velocity_body])
    return NavSample(m.timestamp_us * 1e-6, eta, nu)
