"""Attitude conversions: zyx Euler angles (eq. (4)) <-> unit quaternion (x, y, z, w).

The quaternion rotates body vectors into NED, the same rotation as R(Theta) of eq. (4)
(Fossen 2011, eqs. (2.50) and (2.64)). DroneCAN carries it as ``orientation_xyzw``.
"""

from __future__ import annotations

import math

Quaternion = tuple[float, float, float, float]


def quaternion_from_euler(phi: float, theta: float, psi: float) -> Quaternion:
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    return (x, y, z, w)


def euler_from_quaternion(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """zyx Euler angles of a quaternion (normalised here); theta is clamped to [-pi/2, pi/2]."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 0.0:
        raise ValueError("quaternion has zero or non-finite norm")
    x, y, z, w = x / n, y / n, z / n, w / n
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi
