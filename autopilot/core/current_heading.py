"""Current-aware heading: where the reference leaves the heading free, put the strong surge
axis along the force the current puts on the vehicle.

The VTec U-IV's surge authority is about 127 N, its sway authority about 34 N (eq. (10), Table
1). The thrusters must cancel the current's force; with the body x axis along that force,
surge carries it. The force is the disturbance observer's estimate (``disturbance_observer.py``):
d_hat, the generalised force the nominal model misses, in the body frame; R(Theta) d_hat[:3]
is that force in NED. Its horizontal part is low-passed (time constant ``tau_f``: it also
swings with the vehicle's own motion through the water). The target heading is the direction
of the filtered force, or the opposite one, whichever is nearer (surge thrust is symmetric,
eq. (10)): the vehicle never turns more than 90 degrees. Below ``f_min`` the direction means
nothing and the heading is held.

Why the force and not the current's direction: the surge drag coefficient is 2.5 times the
sway one (X_|u|u -111.7, Y_|v|v -44.4 N s^2/m^2), so the force points closer to the body x
axis than the water does, and the vehicle settles between the two. Measured on the paper's
helix (README, tools/saturation_study.py) this rule beat facing the water's direction and
beat the heading of least static holding load (which for this vehicle puts the current on
the beam: ``sitl.physical_limit.holding_load``), because a moving vehicle's load is not the
static one.

The heading reference follows the target through a critically damped second-order filter of
natural frequency ``omega`` with the rate limited to ``r_max``, so psi_d, psi_dot_d and
psi_ddot_d are continuous (the ANTSMC uses all three). Integrated by forward Euler over each
sample interval, like the controller's own states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CurrentHeadingGains:
    omega: float  # rad/s, natural frequency of the heading filter
    tau_f: float  # s, time constant of the force low pass
    f_min: float  # N, below this horizontal force estimate the heading is held
    r_max: float  # rad/s, heading rate limit


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class CurrentHeading:
    def __init__(self, gains: CurrentHeadingGains, psi0: float) -> None:
        self.gains = gains
        self.psi = psi0  # heading reference, rad (not wrapped: continuous)
        self.r = 0.0  # its rate, rad/s
        self.r_dot = 0.0
        self.fx = 0.0  # low-passed horizontal force estimate in NED, N
        self.fy = 0.0

    def target(self) -> float:
        """The heading to turn to: along the filtered force, the nearer of the two ways."""
        if math.hypot(self.fx, self.fy) < self.gains.f_min:
            return self.psi
        e = _wrap(math.atan2(self.fy, self.fx) - self.psi)
        if e > math.pi / 2:
            e -= math.pi
        elif e < -math.pi / 2:
            e += math.pi
        return self.psi + e

    def step(self, force_ned_x: float, force_ned_y: float, dt: float
             ) -> tuple[float, float, float]:
        """Advance by dt (with the acceleration chosen at the last sample), take the latest
        force estimate (NED, N) and return (psi_d, psi_dot_d, psi_ddot_d) at this sample."""
        g = self.gains
        if dt > 0.0:
            self.psi += dt * self.r
            self.r += dt * self.r_dot
            a = min(1.0, dt / g.tau_f)
            self.fx += a * (force_ned_x - self.fx)
            self.fy += a * (force_ned_y - self.fy)
        acc = g.omega * g.omega * (self.target() - self.psi) - 2.0 * g.omega * self.r
        if abs(self.r) >= g.r_max and acc * self.r > 0.0:  # rate limit: no further speed-up
            self.r = math.copysign(g.r_max, self.r)
            acc = 0.0
        self.r_dot = acc
        return self.psi, self.r, self.r_dot
