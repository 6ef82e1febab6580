"""The commands that move the vehicle's target: GUIDED's setpoints (``guided.py`` says what a
target means), CONDITION_YAW, DO_CHANGE_SPEED and DO_PAUSE_CONTINUE, with ArduSub's semantics.

Each returns None or the reason it refuses; the link turns that into its ACK. What the target
then flies is ``mode_reference.py``'s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from autopilot.core.angles import wrap
from autopilot.core.geodesy import Origin, ned_from_geodetic
from autopilot.core.model import Vec
from autopilot.core.reference import Reference, ReferenceFn
from autopilot.core.reference_model import ReferenceModel
from autopilot.vehicle import config
from autopilot.vehicle.guided import GuidedTarget, Setpoint, in_ned, reachable
from autopilot.vehicle.mission_runner import MissionRunner
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet

NO_NAVIGATION = "no navigation yet"
"""The reason a command that needs the vehicle's position is refused before navigation is up:
a link says "try later" (MAVLink's TEMPORARILY_REJECTED), not "never"."""


class GuidedCommands:
    """What ``Vehicle`` provides to these methods."""

    mode: Mode
    paused: bool
    params: ParamSet
    origin: Origin
    mission: MissionRunner
    refmodel: ReferenceModel
    setpoint: Setpoint | None
    events: list[str]
    last_sample: NavSample | None
    last_ref: Reference | None
    guided_traj_tol: float
    _target: Vec
    _resume_target: Vec
    _stick_moving: np.ndarray
    _need_reset: bool
    _traj: ReferenceFn | None
    _attitude_given: bool

    def guided_position(self, pos: Vec, vel: Vec | None = None, acc: Vec | None = None,
                        t: float | None = None, stream: bool = False) -> None:
        nan6 = np.full(6, np.nan)
        now = self.last_sample.t if self.last_sample is not None else 0.0
        pos = np.asarray(pos, dtype=float)
        here = self.last_sample.eta[:3] if self._need_reset and self.last_sample is not None \
            else self.refmodel.x[:3]
        v3 = np.full(3, np.nan) if vel is None else np.asarray(vel, dtype=float)[:3]
        near = not np.isfinite(pos[:3]).all() or not np.isfinite(v3).all() or \
            float(np.abs(v3).max()) > 1e-3 or \
            float(np.linalg.norm(pos[:3] - here)) <= self.guided_traj_tol
        self._attitude_given = False
        self.setpoint = Setpoint(pos, nan6 if vel is None else np.asarray(vel, dtype=float),
                                 nan6 if acc is None else np.asarray(acc, dtype=float),
                                 now if t is None else t, stream and near, near)
        self._traj = None

    def set_mode(self, mode: Mode | str) -> str | None:
        raise NotImplementedError

    def reposition(self, lat: float, lon: float, alt: float, relative: bool,
                   yaw_deg: float) -> str | None:
        """DO_REPOSITION, ArduSub's semantics: go to (lat, lon) in degrees and the altitude
        (from the surface if ``relative``, else AMSL) in GUIDED, switching to it; NaN keeps
        that coordinate, or the heading flown. Everything is checked before the mode
        changes, so a refused command leaves the vehicle as it was."""
        s = self.last_sample
        if s is None:
            return NO_NAVIGATION
        if any(math.isinf(x) for x in (lat, lon, alt, yaw_deg)):
            return "infinite field"
        if abs(lat) > 90 or abs(lon) > 180:
            return f"lat/lon {lat:g}/{lon:g} out of range"
        x, y, z = s.eta[0], s.eta[1], s.eta[2]
        if lat == lat and lon == lon:
            x, y, _ = ned_from_geodetic(self.origin, math.radians(lat), math.radians(lon), 0.0)
        if alt == alt:
            z = -alt if relative else self.origin.alt - alt
        why = self.reachable(x, y, z)
        if why is not None:
            return why
        if self.mode != Mode.GUIDED:
            why = self.set_mode(Mode.GUIDED)
            if why is not None:
                return why
        yaw = math.radians(yaw_deg) if yaw_deg == yaw_deg else s.eta[5]
        self.guided_position(np.array([x, y, z, 0.0, 0.0, yaw]))
        return None

    def accepts_setpoints(self) -> bool:
        """GUIDED with navigation: ArduSub and PX4 ignore setpoints outside GUIDED/OFFBOARD."""
        return self.mode == Mode.GUIDED and self.last_sample is not None

    def reachable(self, x: float, y: float, z: float) -> str | None:
        return reachable(x, y, z, self.params["MIS_MAX_DIST"])

    def guided_target(self, target: GuidedTarget) -> str | None:
        """A GUIDED target (``guided.py``); the reason when refused. Ignored outside GUIDED."""
        if not self.accepts_setpoints():
            return None
        assert self.last_sample is not None
        got = in_ned(target, self.last_sample.eta, self.params["MIS_MAX_DIST"])
        if isinstance(got, str):
            return got
        p6, v6, a6 = got
        stream = bool(np.isfinite(target.vel).any() or np.isfinite(target.acc).any())
        self.guided_position(p6, v6, a6, t=target.t, stream=stream)
        return None

    def guided_attitude(self, phi: float, theta: float, psi: float) -> None:
        """SET_ATTITUDE_TARGET: this attitude, the position target kept. Ignored outside
        GUIDED."""
        if not self.accepts_setpoints():
            return
        sp = self.setpoint
        target = self.refmodel.x.copy() if sp is None else \
            np.where(np.isfinite(sp.pos), sp.pos, self.refmodel.x)
        target[3:] = (phi, theta, psi)
        self.guided_position(target)
        self._attitude_given = True  # the tilt authority keeps off this attitude

    def guided_yaw(self, angle_deg: float, direction: float, relative: bool) -> str | None:
        """CONDITION_YAW in GUIDED: absolute heading (deg, 0 north, clockwise), or an offset
        of the held heading (``direction`` -1 anticlockwise, +1 or 0 clockwise); the position
        target is kept. Reached through the reference model (rate bound REF_WMAX)."""
        if self.mode != Mode.GUIDED:
            return "only in GUIDED"
        psi = self._target[5] + math.radians(angle_deg) * (-1.0 if direction < 0 else 1.0) \
            if relative else math.radians(angle_deg)
        psi = wrap(psi)
        sp = self.setpoint
        keep = self._target[:3] if sp is None or sp.stream else \
            np.where(np.isfinite(sp.pos[:3]), sp.pos[:3], self._target[:3])
        self.guided_position(np.array([*keep, math.nan, math.nan, psi]))
        return None

    def change_speed(self, speed: float) -> str | None:
        """DO_CHANGE_SPEED: horizontal speed of AUTO legs (from the next leg) and of GUIDED
        position targets (the reference model's x, y velocity limit), as ArduSub's WPNAV
        speed; -2 goes back to MIS_SPEED and REF_VMAX."""
        base = config.reference_model_gains(self.params)
        if speed == -2:
            self.mission.speed = self.mission.settings.speed
            self.refmodel.gains = base
            return None
        if not (math.isfinite(speed) and 0.0 < speed <= 5.0):
            return f"speed {speed:g} m/s is not in (0, 5]"
        self.mission.speed = speed
        v_max = base.v_max.copy()
        v_max[:2] = speed
        self.refmodel.gains = dataclasses.replace(base, v_max=v_max)
        return None

    def pause(self, paused: bool) -> str | None:
        """DO_PAUSE_CONTINUE in AUTO or GUIDED: pause brakes (within REF_AMAX) and holds where
        it stops; continue resumes the current mission item, or the GUIDED target."""
        if self.mode not in (Mode.AUTO, Mode.GUIDED):
            return f"nothing to pause in {self.mode.name}"
        if paused == self.paused:
            return None
        self.paused = paused
        ref = self.last_ref
        if paused:
            if ref is not None:  # brake from where the reference is, without a jump
                self.refmodel.follow(ref)
                self._resume_target = self._target.copy()
                self._target = ref.eta.copy()
            self._stick_moving[:] = True
            self.events.append(f"{self.mode.name} paused")
        else:
            if self.mode == Mode.AUTO:
                self.mission.pause()  # the current item starts again from here
            else:
                self._target = self._resume_target
            self.events.append(f"{self.mode.name} continued")
        return None
