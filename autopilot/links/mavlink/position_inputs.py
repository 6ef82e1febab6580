"""Position fixes and odometry from the companion computer's drivers, as they arrive over
MAVLink: a USBL's fix as GPS_INPUT or GLOBAL_VISION_POSITION_ESTIMATE, motion capture or VIO
as ODOMETRY (``links/position_fix_input.py`` unpacks them, rejections with their reason), for
the onboard estimator (``Vehicle.on_position_input``). On the INS solution (NAV_SOURCE 0)
nothing takes them: that is said once per message kind."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.links.position_fix_input import FIX_MESSAGES, unpack
from autopilot.vehicle.surface import VehicleSurface


class PositionInputs:
    def __init__(self, vehicle: VehicleSurface, say: Callable[[str, int, Any], None]) -> None:
        self.vehicle = vehicle
        self.say = say  # (text, severity, to)
        self._ignored: set[str] = set()
        self.handlers: dict[str, Callable[[Any, Any], None]] = {  # (message, sender)
            kind: self.on_fix for kind in FIX_MESSAGES}

    def on_fix(self, msg: Any, sender: Any) -> None:
        self._give(msg, sender, unpack(msg, self.vehicle.origin,
                                       float(self.vehicle.params["MIS_MAX_DIST"])))

    def _give(self, msg: Any, sender: Any, got: Any) -> None:
        why = self.vehicle.on_position_input(got)
        kind = msg.get_type()
        if why is not None and kind not in self._ignored:
            self._ignored.add(kind)
            self.say(f"{kind} ignored: {why}", m.MAV_SEVERITY_NOTICE, sender)
        elif why is None:
            self._ignored.discard(kind)
