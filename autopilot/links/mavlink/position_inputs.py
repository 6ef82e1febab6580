"""Position fixes and odometry from the companion computer's drivers, as they arrive over
MAVLink: a USBL's fix as GPS_INPUT or GLOBAL_VISION_POSITION_ESTIMATE, motion capture or VIO
as ODOMETRY (``links/position_fix_input.py`` unpacks them, rejections with their reason), for
the onboard estimator (``Vehicle.on_position_input``). On the INS solution (NAV_SOURCE 0)
nothing takes them: that is said once per message kind."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.links.position_fix_input import (
    from_gps_input,
    from_odometry,
    from_vision_position,
)
from autopilot.vehicle.vehicle import Vehicle

DEFAULT_SD = 1.0  # m, a fix's 1-sigma accuracy where its driver gives none


class PositionInputs:
    def __init__(self, vehicle: Vehicle, say: Callable[[str, int, Any], None]) -> None:
        self.vehicle = vehicle
        self.say = say  # (text, severity, to)
        self._ignored: set[str] = set()
        self.handlers: dict[str, Callable[[Any, Any], None]] = {  # (message, sender)
            "GPS_INPUT": self.on_gps_input,
            "GLOBAL_VISION_POSITION_ESTIMATE": self.on_vision_position,
            "ODOMETRY": self.on_odometry,
        }

    def _max_range(self) -> float:
        return float(self.vehicle.params["MIS_MAX_DIST"])

    def on_gps_input(self, msg: Any, sender: Any) -> None:
        self._give(msg, sender, from_gps_input(msg, self.vehicle.origin, DEFAULT_SD,
                                               self._max_range()))

    def on_vision_position(self, msg: Any, sender: Any) -> None:
        self._give(msg, sender, from_vision_position(msg, DEFAULT_SD, self._max_range()))

    def on_odometry(self, msg: Any, sender: Any) -> None:
        self._give(msg, sender, from_odometry(msg))

    def _give(self, msg: Any, sender: Any, got: Any) -> None:
        why = self.vehicle.on_position_input(got)
        kind = msg.get_type()
        if why is not None and kind not in self._ignored:
            self._ignored.add(kind)
            self.say(f"{kind} ignored: {why}", m.MAV_SEVERITY_NOTICE, sender)
        elif why is None:
            self._ignored.discard(kind)
