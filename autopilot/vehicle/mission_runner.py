"""Mission execution in AUTO: the current item, its legs, and what the ground station is told.

Each item runs as a generator that yields one reference per control step (``step``), built
from the guidance segments of ``autopilot.core.guidance``. A leg starts where the previous one
ended, at rest, so the reference is continuous across items; entering AUTO (first start or
resume after a pause) starts the current item afresh from the vehicle's pose.

Semantics, per item (MAVLink ``MAV_CMD``; angles in degrees on the link):

* NAV_WAYPOINT: fly to the point, wait until within the acceptance radius (param2, else
  MIS_RADIUS), report it reached, hold for param1 s. Heading: param4 if set, else MIS_YAW_MODE.
* NAV_LOITER_UNLIM / NAV_LOITER_TIME: fly there, reached, hold forever / param1 s.
* NAV_LOITER_TURNS: fly to the circle of radius param3 (> 0 clockwise) about the point, at
  the bearing the vehicle comes from, reached, then param1 turns; the depth changes linearly
  from the previous depth to the item's: a helix.
* NAV_RETURN_TO_LAUNCH: home's x, y at the current depth. NAV_LAND: ascend at SURF_SPEED
  (here, or to x, y when given) until shallower than SURF_DEPTH, then thrust off.
* NAV_DELAY, CONDITION_DELAY: hold param1 s. CONDITION_YAW: turn in place to param1 (absolute
  or relative, param4) at param2 deg/s in direction param3; later legs keep that heading.
  Conditions run in sequence here (holding position), not in parallel with the next leg as in
  ArduPilot: on a fully actuated vehicle that is the unambiguous reading.
* Heading on legs without one of their own (no param4, MIS_YAW_MODE 0): held, or with
  GUID_CUR_HDG 1 turned by the control loop to put surge along the current's estimated force
  (``autopilot/core/current_heading.py``); a later leg with a heading starts from that one.
* DO_CHANGE_SPEED (param2 m/s, -1 unchanged, -2 back to MIS_SPEED), DO_SET_HOME (param1 1:
  here, else the item's position), DO_JUMP (param1 target, param2 repeats, -1 forever): at once.
* USER_1 as the tilt permit (``mission.TILT_PERMIT``; param1 1 allowed, 0 level): at once,
  for the items that follow it in the mission. An item flies under the last permit before it
  in the mission's order (none: allowed), also when a DO_JUMP or MISSION_SET_CURRENT gets
  there without passing the permit: a survey leg written level stays level on every lap
  (``tilt_allowed``). ATT_TILT_ENABLE 0 keeps the vehicle level whatever the mission says.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np

from autopilot.core import mission as mi
from autopilot.core.angles import wrap_to_pi
from autopilot.core.geodesy import Origin
from autopilot.core.guidance import Helix, Hold, Limits, Move, Segment
from autopilot.core.model import Vec
from autopilot.core.reference import Reference
from autopilot.vehicle.param_registry import ParamSet

# MISSION_STATE (MAVLink MISSION_CURRENT.mission_state)
NO_MISSION, NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 1, 2, 3, 4, 5
STATE_NAMES = {NO_MISSION: "no mission", NOT_STARTED: "not started", ACTIVE: "active",
               PAUSED: "paused", COMPLETE: "complete"}

ItemRun = Generator[Reference, None, int | None]


@dataclass
class Settings:
    speed: float
    accel: float
    radius: float
    along_track: bool
    item0_home: bool
    rate: float
    ang_accel: float
    surf_speed: float
    surf_depth: float
    into_current: bool = False  # GUID_CUR_HDG: legs without a heading of their own are free

    @classmethod
    def from_params(cls, p: ParamSet) -> Settings:
        return cls(p["MIS_SPEED"], p["MIS_ACCEL"], p["MIS_RADIUS"], p["MIS_YAW_MODE"] == 1,
                   p["MIS_ITEM0_HOME"] == 1, p["REF_WMAX"], p["REF_DWMAX"], p["SURF_SPEED"],
                   p["SURF_DEPTH"], p["GUID_CUR_HDG"] == 1)


class MissionRunner:
    def __init__(self, settings: Settings, origin: Origin,
                 set_home: Callable[[Vec], None]) -> None:
        self.settings = settings
        self.origin = origin
        self.set_home = set_home
        self.home: Vec = np.zeros(3)
        self.items: list[mi.MissionItem] = []
        self.current = 0
        self.state = NO_MISSION
        self.reached: list[int] = []  # MISSION_ITEM_REACHED to send, in order
        self.events: list[str] = []
        self.thrust_off = False
        self.speed = settings.speed
        # the tilt authority (ATT_TILT_ENABLE) may act on the item flown: the last
        # TILT_PERMIT before it in the mission says (none: allowed); the operator's
        # parameter still wins
        self.tilt_allowed = True
        self._jumps: dict[int, int] = {}
        self._gen: Generator[Reference, None, None] | None = None
        self._t = 0.0
        self._eta: Vec = np.zeros(6)
        self.pose: Vec = np.zeros(6)  # where the reference is (at rest between legs)
        self.heading = 0.0
        # True on legs (and the holds after them) whose heading nobody set: no param4, no
        # CONDITION_YAW, not along the track; with GUID_CUR_HDG the control loop then steers
        # the heading into the current and reports it back (follow_heading)
        self.heading_free = False
        self._instant = 0  # items done without a control step (DO_JUMP loop guard)

    # -- loading and control from the link -------------------------------------------------
    @property
    def first(self) -> int:
        return 1 if self.settings.item0_home and len(self.items) > 1 else 0

    def load(self, items: list[mi.MissionItem]) -> None:
        """A new mission (already checked): not started, from its first item."""
        self.items = list(items)
        self._jumps = {}
        self.current = self.first
        self.state = NOT_STARTED if items else NO_MISSION
        self._gen = None
        self.speed = self.settings.speed
        self.tilt_allowed = True

    def set_current(self, seq: int, reset_jumps: bool = False) -> str | None:
        if not 0 <= seq < len(self.items):
            return f"item {seq} does not exist (mission has {len(self.items)} items)"
        self.current = seq
        if reset_jumps:
            self._jumps = {}
        if self.state == COMPLETE:
            self.state = PAUSED
        self._gen = None  # running: the new item starts at the next step, from the pose
        return None

    def start(self, t: float, eta: Vec) -> None:
        """AUTO entered (or re-armed in AUTO): run the current item from this pose."""
        if not self.items:  # cleared while in AUTO: hold where the vehicle is
            self._gen = self._hold_forever(np.concatenate([eta[:3], [0.0, 0.0], eta[5:]]))
            return
        if self.state == COMPLETE:
            self.current, self._jumps, self.speed = self.first, {}, self.settings.speed
            self.tilt_allowed = True
        self._t, self._eta = t, eta
        self.pose = eta.copy()
        self.pose[3:5] = 0.0
        self.heading = float(eta[5])
        self.state = ACTIVE
        self.thrust_off = False
        self._gen = self._mission()

    def pause(self) -> None:
        if self.state == ACTIVE:
            self.state = PAUSED
        self._gen = None

    def step(self, t: float, eta: Vec) -> Reference:
        if self._gen is None:
            self.start(t, eta)
        self._t, self._eta = t, eta
        self._instant = 0
        assert self._gen is not None
        return next(self._gen)

    # -- execution ---------------------------------------------------------------------------
    def _limits(self, z_speed: float = math.inf) -> Limits:
        s = self.settings
        return Limits(self.speed, s.accel, s.rate, s.ang_accel, z_speed)

    def _mission(self) -> Generator[Reference, None, None]:
        while self.current < len(self.items):
            item = self.items[self.current]
            self.thrust_off = False
            self.tilt_allowed = self._permit_before(self.current)
            nxt = yield from self._item(item)
            self._instant += 1
            if self._instant > 2 * len(self.items) + 2:
                self.events.append("Mission: DO_JUMP loop without a NAV item: holding")
                break
            self.current = item.seq + 1 if nxt is None else nxt
            if self.current < len(self.items):
                self.events.append(f"Mission: item {self.current} "
                                   f"({self.items[self.current].name})")
        else:
            self.events.append("Mission complete")
        self.current = min(self.current, len(self.items) - 1)
        self.state = COMPLETE
        yield from self._hold_forever(self.pose)

    def _permit_before(self, seq: int) -> bool:
        """The tilt permit item ``seq`` flies under: the last TILT_PERMIT before it."""
        for it in reversed(self.items[:seq]):
            if it.command == mi.TILT_PERMIT:
                return it.param1 == 1
        return True

    @staticmethod
    def _hold_forever(pose: Vec) -> Generator[Reference, None, None]:
        ref = Hold(pose).at(0.0)
        while True:
            yield ref

    def _fly(self, seg: Segment) -> Generator[Reference, None, None]:
        t0 = self._t
        while self._t - t0 < seg.duration:
            self._instant = 0
            yield seg.at(self._t - t0)
        self.pose = seg.end.copy()
        if self.heading_free:  # the leg ends where the loop has turned the heading
            self.pose[5] = self.heading

    def follow_heading(self, psi: float) -> None:
        """The heading the control loop flies on a free leg: later legs start from it."""
        self.heading = float(psi)
        self.pose[5] = self.heading

    def _hold_until(self, done: Callable[[], bool]) -> Generator[Reference, None, None]:
        ref = Hold(self.pose).at(0.0)
        while not done():
            self._instant = 0
            yield ref

    def _wait(self, duration: float) -> Generator[Reference, None, None]:
        t0 = self._t
        yield from self._hold_until(lambda: self._t - t0 >= duration)

    def _arrive(self, radius: float) -> Generator[Reference, None, None]:
        target = self.pose[:3].copy()
        yield from self._hold_until(
            lambda: float(np.linalg.norm(self._eta[:3] - target)) <= radius)

    def _target_pose(self, xyz: tuple[float, float, float], yaw_deg: float) -> Vec:
        x, y, z = xyz
        self.heading_free = False
        if not math.isnan(yaw_deg):
            yaw = math.radians(yaw_deg)
        elif self.settings.along_track and math.hypot(x - self.pose[0], y - self.pose[1]) > 0.1:
            yaw = math.atan2(y - self.pose[1], x - self.pose[0])
        else:
            yaw = self.heading
            self.heading_free = self.settings.into_current
        self.heading = float(wrap_to_pi(yaw))
        return np.array([x, y, z, 0.0, 0.0, self.heading])

    def _item(self, item: mi.MissionItem) -> ItemRun:
        c, p1, p2, p3, p4 = item.command, item.param1, item.param2, item.param3, item.param4
        radius = p2 if c == mi.NAV_WAYPOINT and p2 > 0 else self.settings.radius
        if c in (mi.NAV_WAYPOINT, mi.NAV_LOITER_UNLIM, mi.NAV_LOITER_TIME):
            target = mi.local_position(item, self.origin)
            yield from self._fly(Move(self.pose, self._target_pose(target, p4), self._limits()))
            yield from self._arrive(radius)
            self.reached.append(item.seq)
            if c == mi.NAV_LOITER_UNLIM:
                yield from self._hold_until(lambda: False)
            yield from self._wait(p1 if p1 == p1 else 0.0)
        elif c == mi.NAV_LOITER_TURNS:
            yield from self._loiter_turns(item, radius)
        elif c == mi.NAV_RETURN_TO_LAUNCH:
            target = (float(self.home[0]), float(self.home[1]), float(self.pose[2]))
            yield from self._fly(Move(self.pose, self._target_pose(target, math.nan),
                                      self._limits()))
            yield from self._arrive(radius)
            self.reached.append(item.seq)
        elif c == mi.NAV_LAND:
            x, y = float(self.pose[0]), float(self.pose[1])
            if item.x != 0 or item.y != 0:
                x, y, _ = mi.local_position(item, self.origin)
            end = np.array([x, y, 0.0, 0.0, 0.0, self.heading])
            self.heading_free = self.settings.into_current
            yield from self._fly(Move(self.pose, end, self._limits(self.settings.surf_speed)))
            yield from self._hold_until(lambda: self._eta[2] <= self.settings.surf_depth)
            self.reached.append(item.seq)
            self.events.append("Mission: surfaced, thrust off")
            self.thrust_off = True
        elif c in (mi.NAV_DELAY, mi.CONDITION_DELAY):
            yield from self._wait(p1)
            if c == mi.NAV_DELAY:
                self.reached.append(item.seq)
        elif c == mi.CONDITION_YAW:
            yield from self._condition_yaw(p1, p2, p3, p4)
        elif c == mi.DO_CHANGE_SPEED:
            if p2 > 0:
                self.speed = p2
            elif p2 == -2:
                self.speed = self.settings.speed
        elif c == mi.TILT_PERMIT:
            self.tilt_allowed = p1 == 1
            self.events.append(f"Mission: tilt {'allowed' if self.tilt_allowed else 'forbidden'}"
                               " from here")
        elif c == mi.DO_SET_HOME:
            home = (self._eta[:3].copy() if p1 == 1
                    else np.array(mi.local_position(item, self.origin)))
            self.home = home
            self.set_home(home)
        elif c == mi.DO_JUMP:
            jump_to, repeat = int(p1), int(p2)
            done = self._jumps.get(item.seq, 0)
            if repeat == -1 or done < repeat:
                self._jumps[item.seq] = done + 1
                return jump_to
        return None

    def _loiter_turns(self, item: mi.MissionItem, radius: float) -> ItemRun:
        cx, cy, z1 = mi.local_position(item, self.origin)
        r = item.param3
        bearing = math.atan2(self.pose[1] - cy, self.pose[0] - cx) \
            if math.hypot(self.pose[1] - cy, self.pose[0] - cx) > 1e-6 else 0.0
        along = self.settings.along_track
        yaw = float(wrap_to_pi(bearing + math.copysign(math.pi / 2, r))) if along \
            else self.heading
        self.heading_free = self.settings.into_current and not along
        helix = Helix(cx, cy, r, item.param1, bearing, float(self.pose[2]), z1,
                      self._limits(), yaw, along)
        yield from self._fly(Move(self.pose, helix.pose_at_start(), self._limits()))
        yield from self._arrive(radius)
        self.reached.append(item.seq)
        yield from self._fly(helix)
        self.heading = float(self.pose[5])
        return None

    def _condition_yaw(self, angle: float, rate: float, direction: float,
                       relative: float) -> Generator[Reference, None, None]:
        target = math.radians(angle) + (self.heading if relative == 1 else 0.0)
        turn = float(wrap_to_pi(target - self.heading))
        if direction == 1 and turn < 0:
            turn += 2 * math.pi
        elif direction == -1 and turn > 0:
            turn -= 2 * math.pi
        if relative == 1 and direction != 0:  # a relative turn is the given amount, that way
            turn = direction * abs(math.radians(angle))
        lim = self._limits()
        if rate > 0:
            lim = Limits(lim.speed, lim.accel, math.radians(rate), lim.ang_accel)
        end = self.pose.copy()
        end[5] = self.heading + turn
        self.heading_free = False
        yield from self._fly(Move(self.pose, end, lim, turn=turn))
        self.heading = float(wrap_to_pi(end[5]))

    def take_events(self) -> list[str]:
        ev, self.events = self.events, []
        return ev

    def take_reached(self) -> list[int]:
        r, self.reached = self.reached, []
        return r
