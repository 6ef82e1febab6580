"""GUIDED setpoints: what a target means, whichever link brought it.

A target gives, per component, a position, a velocity and an acceleration (NaN = not given),
a yaw and a yaw rate, in one of four frames (the link maps its own frame numbers onto them):

* LOCAL: north-east-down from the origin;
* LOCAL_OFFSET: position from where the vehicle is, NED axes;
* BODY: velocity and acceleration along the vehicle's axes (rotated to NED), position LOCAL;
* BODY_OFFSET: position, velocity and acceleration along the vehicle's axes, from where it is;
  the yaw is relative to the vehicle's heading.

Neither yaw nor yaw rate: the heading is free (held, or with GUID_CUR_HDG 1 turned with the
current). Velocity or acceleration makes the target a stream that times out (GUID_TIMEOUT).
Refused, with the reason: an infinite field, a position beyond MIS_MAX_DIST from the origin or
above the surface, velocities beyond 10 m/s or 10 rad/s, accelerations beyond 10 m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from autopilot.core import dynamics as dyn
from autopilot.core.model import Vec

LIMIT = 10.0  # m/s, m/s^2, rad/s: beyond this a setpoint is not something to fly


class Frame(Enum):
    LOCAL = "local"
    LOCAL_OFFSET = "local offset"
    BODY = "body"
    BODY_OFFSET = "body offset"


@dataclass(frozen=True)
class GuidedTarget:
    pos: Vec  # (3,) NaN = not given
    vel: Vec  # (3,)
    acc: Vec  # (3,)
    yaw: float  # rad, NaN = not given
    yaw_rate: float  # rad/s, NaN = not given
    frame: Frame = Frame.LOCAL
    t: float | None = None  # vehicle time the target refers to (None: now)


def reachable(x: float, y: float, z: float, max_dist: float) -> str | None:
    """A position the vehicle may be sent to: within ``max_dist`` (MIS_MAX_DIST) of the
    origin, not in the air."""
    if not math.hypot(x, y) <= max_dist:
        return f"target {math.hypot(x, y):.4g} m from the origin (MIS_MAX_DIST {max_dist:g} m)"
    if not -1.0 <= z <= 1e4:
        return f"target depth {z:.4g} m (the vehicle cannot fly)"
    return None


def in_ned(target: GuidedTarget, eta: Vec, max_dist: float) -> tuple[Vec, Vec, Vec] | str:
    """The target as NED (6,) position, velocity and acceleration (roll and pitch level,
    NaN where not given), or the reason it is refused."""
    pos, vel, acc = (np.asarray(a, dtype=float) for a in (target.pos, target.vel, target.acc))
    R = dyn.R_matrix(eta)
    yaw = target.yaw
    if target.frame == Frame.LOCAL_OFFSET:
        pos = pos + eta[:3]
    elif target.frame == Frame.BODY:
        vel, acc = R @ vel, R @ acc
    elif target.frame == Frame.BODY_OFFSET:
        pos, vel, acc = eta[:3] + R @ pos, R @ vel, R @ acc
        yaw = yaw + eta[5]
    p6 = np.concatenate([pos, [0.0, 0.0], [yaw]])
    v6 = np.concatenate([vel, [np.nan, np.nan], [target.yaw_rate]])
    a6 = np.concatenate([acc, [np.nan, np.nan, np.nan]])
    every = np.concatenate([p6, v6, a6])
    if np.isinf(every).any():
        return "infinite field"
    if np.isfinite(pos).any():  # unset components: where the vehicle is
        x, y, z = np.where(np.isfinite(pos), pos, eta[:3]).tolist()
        why = reachable(x, y, z, max_dist)
        if why is not None:
            return why
    if np.nanmax(np.abs(v6[:3]), initial=0.0) > LIMIT or \
            np.nanmax(np.abs(a6), initial=0.0) > LIMIT or abs(np.nan_to_num(v6[5])) > LIMIT:
        return "velocity or acceleration beyond 10 m/s, 10 m/s^2, 10 rad/s"
    return p6, v6, a6


@dataclass
class Setpoint:
    """A GUIDED setpoint in NED; NaN components are not set."""

    pos: Vec  # (6,) x, y, z, roll, pitch, yaw
    vel: Vec  # (6,)
    acc: Vec  # (6,)
    t: float  # vehicle time the setpoint refers to (s)
    stream: bool  # velocity or trajectory: times out
    near: bool = True  # a trajectory sample (see ``direct``), not a far place to stop at

    @property
    def direct(self) -> bool:
        """Position and velocity both given for x, y, z: a trajectory sample, tracked as is
        (a stream that starts away from the vehicle is flown from there, as the paper's
        reaching phase). Except a position farther than GUID_TRAJ_TOL from the reference with
        velocity 0: that is a place to go to and stop, flown through the reference model's
        speed and acceleration limits (as ArduSub flies a far target at its waypoint speed),
        not a step the controller would fly at full thrust."""
        return bool(self.near and np.isfinite(self.pos[:3]).all()
                    and np.isfinite(self.vel[:3]).all())
