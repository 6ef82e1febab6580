"""The onboard estimator's health as the vehicle shows and judges it (NAV_SOURCE 1, 2).

Shown (``nav_status``, read by telemetry): EKF_STATUS_REPORT's flags and innovation test ratios
(``Navigator.report``), the 1-sigma horizontal and vertical position accuracy, and per sensor
whether it is present and healthy. A sensor is healthy while the filter fused one of its
measurements within ``FRESH_S[kind]`` (of the filter's time): a sensor that stops, or whose
every measurement is refused (gated, non-finite, the DVL's (0, 0, 0)), turns unhealthy.

Judged (``NavMonitor``, the ``estimator`` failsafe, action ``FS_NAV_ACTION``):

* divergence: the covariance not finite, or at least two of the velocity, horizontal position
  and compass test ratios at or above ``FS_NAV_THRESH`` for ``OVER_S`` (ArduPilot's EKF
  failsafe rule: one bad sensor alone is its gate's business, two together say the filter
  itself is wrong);
* velocity aiding lost: in a mode that holds or flies a position, no DVL (or odometry)
  velocity fused for ``FS_NAV_VEL_TMO``. Once fired it lasts until velocity aiding is back,
  whatever mode the action took the vehicle to.

Said (``NavMonitor.aiding_events``), armed or not: velocity aiding going (dead reckoning from
then on: the DVL lost bottom lock, its reports refused, its link quiet) and coming back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from autopilot.vehicle.navigator import AIDING_S, ESTIMATOR, Navigator
from autopilot.vehicle.status import NavStatus

# s of the filter's time: a sensor fused this recently is healthy (a few of its periods:
# IMU 200 Hz, magnetometer and depth 10-50 Hz, the DVL 4-8 Hz, USBL 1 Hz with 0.5 s latency,
# motion capture 50 Hz)
FRESH_S = {"imu": 0.1, "mag": 1.0, "depth": 1.0, "dvl": 2.0, "position": 3.0,
           "odometry": 0.5}
OVER_S = 1.0  # s: the test ratios beyond FS_NAV_THRESH this long is divergence


def _age(nav: Navigator, *kinds: str) -> float:
    newest = max(nav.last_fused.get(k, -math.inf) for k in kinds)
    return nav.est.t - newest


def nav_status(nav: Navigator) -> NavStatus:
    flags, vel, pos_h, pos_v, compass = nav.report()
    present = ["imu", "mag", "depth", "dvl" if nav.source == ESTIMATOR else "odometry"]
    if "position" in nav.last_fused:  # fixes are optional: present once one was fused
        present.append("position")
    aligned = nav.aligned
    sensors = tuple((k, aligned and _age(nav, k) <= FRESH_S[k]) for k in present)
    if aligned:
        sd = nav.est.sd()
        h_sd, v_sd = math.hypot(sd["sd_x"], sd["sd_y"]), sd["sd_z"]
    else:
        h_sd = v_sd = math.nan
    return NavStatus(flags, vel, pos_h, pos_v, compass, h_sd, v_sd, sensors,
                     nav.attitude_ok())


@dataclass
class NavMonitor:
    threshold: float  # FS_NAV_THRESH; 0: divergence not judged
    velocity_timeout: float  # s, FS_NAV_VEL_TMO; 0: not judged
    _over_since: float | None = None
    _velocity_lost: bool = False
    _needed_since: float | None = None  # t at which a mode started needing velocity aiding
    _aided: bool | None = None  # velocity aiding at the last aiding_events

    def aiding_events(self, nav: Navigator) -> list[str]:
        """Velocity aiding lost or back since the last call (nothing before it first came)."""
        aided = nav.velocity_aided()
        if aided == self._aided or (self._aided is None and not aided):
            return []
        first, self._aided = self._aided is None, aided
        what = "DVL" if nav.source == ESTIMATOR else "odometry"
        return [f"velocity aiding ({what})" if first else f"velocity aiding back ({what})"
                if aided else
                f"velocity aiding lost: no {what} velocity for {AIDING_S:g} s, dead reckoning"]

    def failure(self, nav: Navigator, needs_velocity: bool) -> tuple[str, bool] | None:
        """(what is wrong, whether the filter itself diverged), or None while healthy."""
        if not nav.aligned:
            self._over_since = None
            return None
        e = nav.est
        return self.judge(e.t, e.status_ratios(), bool(np.all(np.isfinite(e.P))),
                          _age(nav, "dvl", "odometry"), needs_velocity)

    def judge(self, t: float, ratios: Mapping[str, float], finite: bool,
              velocity_age: float, needs_velocity: bool) -> tuple[str, bool] | None:
        """The rules on the filter's numbers at its time ``t``: its test ratios, whether its
        covariance is finite, and the age of its newest velocity measurement."""
        if not finite:
            return "estimator diverged: covariance not finite", True
        over = [k for k in ("velocity", "pos_horiz", "compass")
                if self.threshold > 0 and ratios[k] >= self.threshold]
        if len(over) >= 2:
            self._over_since = t if self._over_since is None else self._over_since
            if t - self._over_since >= OVER_S:
                said = ", ".join(f"{k} {ratios[k]:.2f}" for k in over)
                return (f"estimator diverged: test ratios {said} at or above FS_NAV_THRESH "
                        f"{self.threshold:g} for {OVER_S:g} s"), True
        else:
            self._over_since = None
        if needs_velocity and self._needed_since is None:
            self._needed_since = t
        elif not needs_velocity and not self._velocity_lost:
            self._needed_since = None
        if self.velocity_timeout > 0 and self._needed_since is not None:
            # counted from the last velocity fused, or from when a mode first needed one (a
            # vehicle forced into GUIDED without aiding gets the whole timeout)
            self._velocity_lost = min(velocity_age, t - self._needed_since) \
                > self.velocity_timeout
        else:
            self._velocity_lost = False
        if self._velocity_lost:
            return f"no velocity aiding for {self.velocity_timeout:g} s", False
        return None
