"""Mission guidance: each leg as a time-parameterised reference eta_d(t), eta_d'(t), eta_d''(t).

Every segment starts and ends at rest, and its path parameter follows a smooth rest-to-rest
profile whose acceleration is continuous (a raised-cosine ramp, jerk bounded by pi A^2 / (2 V)).
Segments are joined end to start, so the reference the ANTSMC sees is continuous in pose,
velocity and acceleration across waypoints: no reference step and no thrust spike there.

* ``Profile``: the scalar rest-to-rest motion s(t), 0 -> L, with |s'| <= V and |s''| <= A.
* ``Move``: a straight line in (x, y, z, roll, pitch, yaw) from one pose to another, every axis
  on the same normalised profile, so the path is exact (no corner cutting) and every axis
  arrives at once; the duration respects the speed and acceleration limits of each axis.
* ``Helix``: a circle about a vertical axis with a linear depth change (NAV_LOITER_TURNS), the
  paper's trajectory as a mission item; the centripetal acceleration counts against A.
* ``Hold``: a fixed pose for a time (or forever).

Pure functions of time (no state), so a paused leg is restarted, never resumed half-way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.core.angles import wrap_to_pi
from autopilot.core.model import Vec
from autopilot.core.reference import Reference

TWO_PI = 2.0 * math.pi
ZERO6 = np.zeros(6)


@dataclass(frozen=True)
class Limits:
    speed: float  # m/s along the path (translation)
    accel: float  # m/s^2 along the path, and centripetal on a helix
    rate: float  # rad/s, each angle
    ang_accel: float  # rad/s^2, each angle
    z_speed: float = math.inf  # m/s, vertical (SURFACE-like ascent)


class Profile:
    """Rest-to-rest s(t) on [0, T]: raised-cosine acceleration ramps of length Ta to speed V,
    cruise, and the mirror image down. Peak acceleration 2 V / Ta = A."""

    def __init__(self, length: float, v_max: float, a_max: float) -> None:
        self.length = length
        if length <= 0.0:
            self.v, self.ta, self.tc, self.duration = 0.0, 0.0, 0.0, 0.0
            return
        v = v_max
        if 2.0 * v * v / a_max > length:  # no room to reach v_max: triangle-like profile
            v = math.sqrt(a_max * length / 2.0)
        self.v = v
        self.ta = 2.0 * v / a_max
        self.tc = (length - v * self.ta) / v
        self.duration = 2.0 * self.ta + self.tc

    def _ramp(self, t: float) -> tuple[float, float, float]:
        v, ta = self.v, self.ta
        w = TWO_PI / ta
        return (v * (t * t / (2.0 * ta) + (math.cos(w * t) - 1.0) / (w * w * ta)),
                v * (t / ta - math.sin(w * t) / TWO_PI),
                v / ta * (1.0 - math.cos(w * t)))

    def at(self, t: float) -> tuple[float, float, float]:
        """(s, s', s'') at time t; before 0 at the start, after the end at rest at L."""
        if self.duration == 0.0 or t >= self.duration:
            return self.length, 0.0, 0.0
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t < self.ta:
            return self._ramp(t)
        if t <= self.ta + self.tc:
            return self.v * self.ta / 2.0 + self.v * (t - self.ta), self.v, 0.0
        s, v, a = self._ramp(self.duration - t)
        return self.length - s, v, -a


class Segment:
    duration: float
    end: Vec  # the pose at the end (at rest)

    def at(self, t: float) -> Reference:
        raise NotImplementedError


class Hold(Segment):
    def __init__(self, pose: Vec, duration: float = math.inf) -> None:
        self.end = np.array(pose, dtype=float)
        self.duration = duration
        self._ref = Reference(self.end, ZERO6, ZERO6)

    def at(self, t: float) -> Reference:
        return self._ref


class Move(Segment):
    """Straight line from ``start`` to ``end`` (angles the short way unless ``turn`` is given:
    the yaw change in rad, signed, which may exceed half a turn)."""

    def __init__(self, start: Vec, end: Vec, lim: Limits, turn: float | None = None) -> None:
        self.start = np.array(start, dtype=float)
        d = np.array(end, dtype=float) - self.start
        d[3:] = wrap_to_pi(d[3:])
        if turn is not None:
            d[5] = turn
        self.delta = d
        self.end = self.start + d
        self.end[3:] = wrap_to_pi(self.end[3:])
        # normalised profile on [0, 1]: the slowest axis sets the pace
        v, a = math.inf, math.inf
        lin = float(np.linalg.norm(d[:3]))
        if lin > 0.0:
            v, a = lim.speed / lin, lim.accel / lin
        if abs(d[2]) > 0.0 and math.isfinite(lim.z_speed):
            v = min(v, lim.z_speed / abs(d[2]))
        for ang in np.abs(d[3:]):
            if ang > 0.0:
                v, a = min(v, lim.rate / ang), min(a, lim.ang_accel / ang)
        self.profile = Profile(1.0, v, a) if math.isfinite(v) else Profile(0.0, 1.0, 1.0)
        self.duration = self.profile.duration

    def at(self, t: float) -> Reference:
        s, sd, sdd = self.profile.at(t)
        eta = self.start + self.delta * s
        eta[3:] = wrap_to_pi(eta[3:])
        return Reference(eta, self.delta * sd, self.delta * sdd)


class Helix(Segment):
    """Circle of ``radius`` about (cx, cy), ``turns`` turns (positive radius: clockwise seen
    from above, as NAV_LOITER_TURNS), depth z0 -> z1 linearly along the way, entered at bearing
    ``theta0`` from the centre. Yaw fixed at ``yaw`` or, with ``along_track``, the tangent."""

    def __init__(self, cx: float, cy: float, radius: float, turns: float, theta0: float,
                 z0: float, z1: float, lim: Limits, yaw: float, along_track: bool) -> None:
        self.c = (cx, cy)
        self.r = abs(radius)
        self.dir = 1.0 if radius > 0 else -1.0
        self.theta0 = theta0
        self.sweep = self.dir * TWO_PI * turns
        self.z0, self.dz = z0, z1 - z0
        self.yaw, self.along_track = yaw, along_track
        length = math.hypot(self.r * self.sweep, self.dz)
        # centripetal acceleration v_h^2 / r within the limit, and the yaw rate when it turns
        v = min(lim.speed, math.sqrt(lim.accel * self.r))
        if along_track:
            v = min(v, lim.rate * self.r)
        self.profile = Profile(length, v, lim.accel)
        self.length = length
        self.duration = self.profile.duration
        self.end = self.at(self.duration).eta

    def pose_at_start(self) -> Vec:
        return self.at(0.0).eta

    def at(self, t: float) -> Reference:
        s, sd, sdd = self.profile.at(t)
        k = 1.0 / self.length
        th = self.theta0 + self.sweep * s * k
        thd, thdd = self.sweep * sd * k, self.sweep * sdd * k
        c, sn = math.cos(th), math.sin(th)
        r = self.r
        yaw, yawd, yawdd = self.yaw, 0.0, 0.0
        if self.along_track:
            yaw, yawd, yawdd = float(wrap_to_pi(th + self.dir * math.pi / 2.0)), thd, thdd
        eta = np.array([self.c[0] + r * c, self.c[1] + r * sn, self.z0 + self.dz * s * k,
                        0.0, 0.0, yaw])
        eta_dot = np.array([-r * sn * thd, r * c * thd, self.dz * sd * k, 0.0, 0.0, yawd])
        eta_ddot = np.array([-r * c * thd * thd - r * sn * thdd,
                             -r * sn * thd * thd + r * c * thdd, self.dz * sdd * k,
                             0.0, 0.0, yawdd])
        return Reference(eta, eta_dot, eta_ddot)
