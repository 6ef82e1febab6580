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

The filter is a compiled function (``autopilot.core.jit``) over its state vector [psi, r,
r_dot, fx, fy]; ``CurrentHeading`` holds one such state for Python callers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.core.angles import wrap
from autopilot.core.jit import njit
from autopilot.core.model import Vec

PSI, R, R_DOT, FX, FY = range(5)  # state vector
N_HEADING = 5


@dataclass(frozen=True)
class CurrentHeadingGains:
    omega: float  # rad/s, natural frequency of the heading filter
    tau_f: float  # s, time constant of the force low pass
    f_min: float  # N, below this horizontal force estimate the heading is held
    r_max: float  # rad/s, heading rate limit


@njit
def target(h: Vec, f_min: float) -> float:
    """The heading to turn to: along the filtered force, the nearer of the two ways."""
    if math.hypot(h[FX], h[FY]) < f_min:
        return h[PSI]
    e = wrap(math.atan2(h[FY], h[FX]) - h[PSI])
    if e > math.pi / 2:
        e -= math.pi
    elif e < -math.pi / 2:
        e += math.pi
    return h[PSI] + e


@njit
def heading_step(h: Vec, omega: float, tau_f: float, f_min: float,
                 r_max: float, force_ned_x: float, force_ned_y: float, dt: float) -> None:
    """Advance the state ``h`` by dt (with the acceleration chosen at the last sample), take
    the latest force estimate (NED, N) and leave (psi_d, psi_dot_d, psi_ddot_d) of this sample
    in h[PSI], h[R], h[R_DOT]."""
    if dt > 0.0:
        h[PSI] += dt * h[R]
        h[R] += dt * h[R_DOT]
        a = min(1.0, dt / tau_f)
        h[FX] += a * (force_ned_x - h[FX])
        h[FY] += a * (force_ned_y - h[FY])
    acc = omega * omega * (target(h, f_min) - h[PSI]) - 2.0 * omega * h[R]
    if abs(h[R]) >= r_max and acc * h[R] > 0.0:  # rate limit: no further speed-up
        h[R] = math.copysign(r_max, h[R])
        acc = 0.0
    h[R_DOT] = acc


class CurrentHeading:
    """One heading filter for Python callers (the control step keeps its state in its own
    state vector, ``autopilot.core.control``)."""

    def __init__(self, gains: CurrentHeadingGains, psi0: float) -> None:
        self.gains = gains
        self.h = np.zeros(N_HEADING)
        self.h[PSI] = psi0  # heading reference, rad (not wrapped: continuous)

    @property
    def psi(self) -> float:
        return float(self.h[PSI])

    @property
    def r(self) -> float:
        return float(self.h[R])

    @property
    def r_dot(self) -> float:
        return float(self.h[R_DOT])

    def step(self, force_ned_x: float, force_ned_y: float, dt: float
             ) -> tuple[float, float, float]:
        """``heading_step``; returns (psi_d, psi_dot_d, psi_ddot_d) at this sample."""
        g = self.gains
        heading_step(self.h, g.omega, g.tau_f, g.f_min, g.r_max, float(force_ned_x),
                     float(force_ned_y), float(dt))
        return self.psi, self.r, self.r_dot
