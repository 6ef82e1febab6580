"""The vehicle as a link sees it (issue 15): one small, typed surface.

A link (``links/mavlink/``: commands, setpoints, missions, position inputs, the server) holds a
``VehicleSurface``, never the ``Vehicle`` class itself, so mypy checks that it uses nothing
else. The surface has three parts:

* **state to read**, as read-only properties: the mode, armed, the last navigation sample,
  the origin, the parameters, the mission's progress and the accessories. Telemetry reads the
  frozen snapshot ``status()`` (``status.py``) instead;
* **commands**, each returning None when accepted or the reason it refuses, which the link
  turns into its ACK or STATUSTEXT. A few cannot refuse and return None (``disarm``,
  ``guided_attitude``, ``load_mission``);
* **inputs** the link forwards: the pilot's sticks, the ground station's heartbeat, position
  fixes.

``Vehicle`` satisfies it structurally, with no inheritance. tests/test_layers.py checks that no
link imports the ``Vehicle`` class (``ARM_FORCE_MAGIC``, a constant of ``vehicle.py``, is
imported).
"""

from __future__ import annotations

from typing import Protocol

from autopilot.core.geodesy import Origin
from autopilot.core.mission import MissionItem
from autopilot.core.model import Vec
from autopilot.vehicle.guided import GuidedTarget
from autopilot.vehicle.mission_runner import Settings
from autopilot.vehicle.modes import Mode
from autopilot.vehicle.nav_input import NavSample
from autopilot.vehicle.param_registry import ParamSet
from autopilot.vehicle.pilot import PilotInput
from autopilot.vehicle.sensor_input import OdometrySample, PositionSample, Rejection
from autopilot.vehicle.status import VehicleStatus


class MissionSurface(Protocol):
    """The mission's progress (``MissionRunner``) as the mission microservice needs it."""

    @property
    def items(self) -> list[MissionItem]: ...

    @property
    def settings(self) -> Settings: ...

    @property
    def current(self) -> int: ...

    @property
    def state(self) -> int: ...

    @property
    def first(self) -> int: ...

    def set_current(self, seq: int, reset_jumps: bool = False) -> str | None: ...

    def take_reached(self) -> list[int]: ...


class AccessoriesSurface(Protocol):
    """Lights, servos, relays, the gripper and RC pass-through (``accessories.py``)."""

    def set_servo(self, number: int, pulse: float) -> str | None: ...

    def set_relay(self, instance: int, setting: float) -> str | None: ...

    def grip(self, action: str) -> str | None: ...

    def rc_input(self, channels: list[int]) -> None: ...


class VehicleSurface(Protocol):
    """What a link may read of the vehicle and ask of it (module docstring)."""

    # -- state, read-only -----------------------------------------------------------------------
    @property
    def mode(self) -> Mode: ...

    @property
    def armed(self) -> bool: ...

    @property
    def last_sample(self) -> NavSample | None: ...

    @property
    def origin(self) -> Origin: ...

    @property
    def params(self) -> ParamSet: ...

    @property
    def mission(self) -> MissionSurface: ...

    @property
    def accessories(self) -> AccessoriesSurface: ...

    def status(self) -> VehicleStatus: ...

    # -- commands: None when accepted, else the reason --------------------------------------------
    def arm(self, force: bool = False) -> str | None: ...

    def disarm(self, reason: str = "") -> None: ...

    def set_mode(self, mode: Mode | str) -> str | None: ...

    def return_to_launch(self) -> str | None: ...

    def load_mission(self, items: list[MissionItem]) -> None: ...

    def start_mission(self, first: int | None = None) -> str | None: ...

    def set_home(self, home_ned: Vec | None = None) -> str | None: ...

    def reposition(self, lat: float, lon: float, alt: float, relative: bool,
                   yaw_deg: float) -> str | None: ...

    def reachable(self, x: float, y: float, z: float) -> str | None: ...

    def accepts_setpoints(self) -> bool: ...

    def guided_target(self, target: GuidedTarget) -> str | None: ...

    def guided_attitude(self, phi: float, theta: float, psi: float) -> None: ...

    def guided_yaw(self, angle_deg: float, direction: float, relative: bool) -> str | None: ...

    def change_speed(self, speed: float) -> str | None: ...

    def pause(self, paused: bool) -> str | None: ...

    def start_motor_test(self, p: list[float], wall: float) -> str | None: ...

    # -- inputs -----------------------------------------------------------------------------------
    def manual_control(self, x: float, y: float, z: float, r: float, buttons: int, wall: float,
                       pitch: float = 0.0, roll: float = 0.0) -> PilotInput: ...

    def pilot_input(self, x: float, y: float, z: float, r: float, wall: float,
                    roll: float = 0.0, pitch: float = 0.0) -> None: ...

    def on_gcs_heartbeat(self, wall: float) -> None: ...

    def on_position_input(self, sample: PositionSample | OdometrySample | Rejection
                          ) -> str | None: ...
