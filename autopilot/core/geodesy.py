"""Local NED <-> geodetic, on the tangent plane at an origin (WGS-84 radii of curvature).

lat = lat0 + x / R_N, lon = lon0 + y / (R_E cos lat0), height = h0 - z, with the meridian and
prime-vertical radii R_N = a (1 - e^2) / (1 - e^2 sin^2 lat0)^(3/2), R_E = a / sqrt(1 - e^2
sin^2 lat0). Exact inverse of itself; the flat-earth error is below 1 mm within 100 m of the
origin and about 8 cm at 1 km, far below what a UUV's navigation resolves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class Origin:
    lat: float  # rad
    lon: float  # rad
    alt: float  # m, height of the water surface (z = 0)

    @property
    def radii(self) -> tuple[float, float]:
        s = math.sin(self.lat)
        d = 1.0 - WGS84_E2 * s * s
        return WGS84_A * (1.0 - WGS84_E2) / d**1.5, WGS84_A / math.sqrt(d)

    @classmethod
    def from_degrees(cls, lat_deg: float, lon_deg: float, alt: float) -> Origin:
        return cls(math.radians(lat_deg), math.radians(lon_deg), alt)


def geodetic_from_ned(o: Origin, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(lat rad, lon rad, height m) of the NED point (x, y, z)."""
    r_n, r_e = o.radii
    return o.lat + x / r_n, o.lon + y / (r_e * math.cos(o.lat)), o.alt - z


def ned_from_geodetic(o: Origin, lat: float, lon: float, height: float
                      ) -> tuple[float, float, float]:
    r_n, r_e = o.radii
    return (lat - o.lat) * r_n, (lon - o.lon) * r_e * math.cos(o.lat), o.alt - height
