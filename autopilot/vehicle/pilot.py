"""Pilot input (MANUAL_CONTROL sticks) and what it asks for in the station-keeping modes, with
ArduSub's conventions:

* ALT_HOLD: the heave stick is a climb rate, up to ``PILOT_SPEED_UP`` rising and
  ``PILOT_SPEED_DN`` sinking (0: the same as up, as ArduSub); at neutral the depth is held.
* POSHOLD: the sticks are velocities, forward and lateral along the vehicle's heading up to
  ``PILOT_SPEED_XY``, heave as in ALT_HOLD, yaw up to ``MAN_YAW_RATE``; the held pose follows,
  and is held where the sticks return to neutral.
* A stick inside ``MAN_DEADBAND`` (a fraction of full stick) is neutral; beyond it the command
  grows linearly from 0 to full, so it has no step at the edge of the deadband.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.core.model import Vec


@dataclass
class PilotInput:
    x: float = 0.0  # -1 ... 1 forward
    y: float = 0.0  # -1 ... 1 right
    z: float = 0.0  # -1 ... 1 down
    r: float = 0.0  # -1 ... 1 yaw right
    wall: float = -math.inf


@dataclass(frozen=True)
class PilotSettings:
    speed_up: float  # m/s, PILOT_SPEED_UP
    speed_dn: float  # m/s, PILOT_SPEED_DN (0 = speed_up)
    speed_xy: float  # m/s, PILOT_SPEED_XY
    yaw_rate: float  # rad/s, MAN_YAW_RATE
    deadband: float  # fraction of full stick, MAN_DEADBAND


def shaped(stick: float, deadband: float) -> float:
    """The stick past its deadband, rescaled to -1 ... 1 (0 inside the deadband)."""
    a = abs(stick)
    if a <= deadband:
        return 0.0
    return math.copysign(min(1.0, (a - deadband) / (1.0 - deadband)), stick)


def climb_rate(stick_z: float, s: PilotSettings) -> float:
    """Velocity down (NED, m/s) the heave stick asks for (+ down); 0 at neutral."""
    z = shaped(stick_z, s.deadband)
    return z * (s.speed_dn or s.speed_up) if z > 0 else z * s.speed_up


def velocity_command(p: PilotInput, psi: float, s: PilotSettings, horizontal: bool
                     ) -> Vec:
    """eta_dot target (6,) the sticks ask for; NaN on axes at neutral (hold there).

    ``horizontal``: forward, lateral and yaw sticks are velocities too (POSHOLD); otherwise
    only heave (ALT_HOLD, where the pilot drives surge and sway directly)."""
    v = np.full(6, np.nan)
    w = climb_rate(p.z, s)
    if w != 0.0:
        v[2] = w
    if horizontal:
        fwd, lat = shaped(p.x, s.deadband), shaped(p.y, s.deadband)
        if fwd or lat:
            c, sn = math.cos(psi), math.sin(psi)
            v[0] = s.speed_xy * (c * fwd - sn * lat)  # body forward/right -> north/east
            v[1] = s.speed_xy * (sn * fwd + c * lat)
        yaw = shaped(p.r, s.deadband)
        if yaw:
            v[5] = yaw * s.yaw_rate
    return v
