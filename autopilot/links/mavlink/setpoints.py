"""Setpoints and pilot input as they arrive over MAVLink, unpacked into the vehicle's terms:
SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT (type_mask and frame -> ``vehicle/guided.py``'s
GuidedTarget), SET_ATTITUDE_TARGET, MANUAL_CONTROL (``vehicle/joystick.py``) and
RC_CHANNELS_OVERRIDE (``rc_input.py``). A refusal raises ValueError with the reason, which the
server says as "KIND refused: reason" (at most once a second per kind)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from autopilot.core.attitude import euler_from_quaternion
from autopilot.core.geodesy import ned_from_geodetic
from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.links.mavlink.rc_input import RcInput, manual_control_axes
from autopilot.vehicle.guided import Frame, GuidedTarget
from autopilot.vehicle.surface import VehicleSurface

LOCAL_FRAMES = {m.MAV_FRAME_LOCAL_NED: Frame.LOCAL,
                m.MAV_FRAME_LOCAL_OFFSET_NED: Frame.LOCAL_OFFSET,
                m.MAV_FRAME_BODY_NED: Frame.BODY, m.MAV_FRAME_BODY_OFFSET_NED: Frame.BODY_OFFSET,
                m.MAV_FRAME_BODY_FRD: Frame.BODY_OFFSET}
GLOBAL_FRAMES = (m.MAV_FRAME_GLOBAL_INT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_FRAME_GLOBAL,
                 m.MAV_FRAME_GLOBAL_RELATIVE_ALT)
RELATIVE_GLOBAL = (m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT)
# type_mask bits (POSITION_TARGET_TYPEMASK): ignore position, velocity, acceleration (3 bits
# each), bit 9 force instead of acceleration, 10 ignore yaw, 11 ignore yaw rate
POS_BITS, VEL_BITS, ACC_BITS, FORCE_BIT, YAW_BIT, RATE_BIT = 0x7, 0x38, 0x1C0, 0x200, 0x400, 0x800


def guided_target(mask: int, frame: Frame, pos: list[float], vel: list[float],
                  acc: list[float], yaw: float, yaw_rate: float, t: float) -> GuidedTarget:
    """The components type_mask keeps (the others NaN)."""
    nan3 = [math.nan] * 3
    return GuidedTarget(
        np.array(nan3 if mask & POS_BITS else pos, dtype=float),
        np.array(nan3 if mask & VEL_BITS else vel, dtype=float),
        np.array(nan3 if mask & ACC_BITS or mask & FORCE_BIT else acc, dtype=float),
        math.nan if mask & YAW_BIT else yaw, math.nan if mask & RATE_BIT else yaw_rate, frame, t)


class Setpoints:
    def __init__(self, vehicle: VehicleSurface, rc: RcInput, sysid: Callable[[], int],
                 vehicle_time: Callable[[], float]) -> None:
        self.vehicle = vehicle
        self.rc = rc
        self.sysid = sysid
        self.vehicle_time = vehicle_time
        self.handlers: dict[str, Callable[[Any, Any], None]] = {  # (message, sender)
            "SET_POSITION_TARGET_LOCAL_NED": self.on_position_target_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self.on_position_target_global,
            "SET_ATTITUDE_TARGET": self.on_attitude_target,
            "MANUAL_CONTROL": self.on_manual_control,
            "RC_CHANNELS_OVERRIDE": self.on_rc_override,
        }

    def _time(self, time_boot_ms: int) -> float:
        """The vehicle time a setpoint refers to: its time_boot_ms when plausible."""
        now = self.vehicle_time()
        t = time_boot_ms * 1e-3
        return t if 0 < t and abs(t - now) < 5.0 else now

    def _apply(self, target: GuidedTarget) -> None:
        why = self.vehicle.guided_target(target)
        if why is not None:
            raise ValueError(why)

    def on_position_target_local(self, msg: Any, sender: Any = None) -> None:
        if not self.vehicle.accepts_setpoints():
            return
        frame = LOCAL_FRAMES.get(msg.coordinate_frame)
        if frame is None:
            raise ValueError(f"frame {msg.coordinate_frame} not supported")
        self._apply(guided_target(msg.type_mask, frame, [msg.x, msg.y, msg.z],
                                  [msg.vx, msg.vy, msg.vz], [msg.afx, msg.afy, msg.afz],
                                  msg.yaw, msg.yaw_rate, self._time(msg.time_boot_ms)))

    def on_position_target_global(self, msg: Any, sender: Any = None) -> None:
        v = self.vehicle
        if not v.accepts_setpoints():
            return
        if msg.coordinate_frame not in GLOBAL_FRAMES:
            raise ValueError(f"frame {msg.coordinate_frame} not supported")
        x, y, _ = ned_from_geodetic(v.origin, math.radians(msg.lat_int * 1e-7),
                                    math.radians(msg.lon_int * 1e-7), 0.0)
        z = -msg.alt if msg.coordinate_frame in RELATIVE_GLOBAL else v.origin.alt - msg.alt
        self._apply(guided_target(msg.type_mask, Frame.LOCAL, [x, y, z],
                                  [msg.vx, msg.vy, msg.vz], [msg.afx, msg.afy, msg.afz],
                                  msg.yaw, msg.yaw_rate, self._time(msg.time_boot_ms)))

    def on_attitude_target(self, msg: Any, sender: Any = None) -> None:
        if not self.vehicle.accepts_setpoints() or msg.type_mask & 0x80:  # attitude ignored
            return
        q = np.array(msg.q, dtype=float)
        if not np.isfinite(q).all() or not 0.5 < float(np.linalg.norm(q)) < 2.0:
            raise ValueError("attitude quaternion not finite or not near unit length")
        self.vehicle.guided_attitude(*euler_from_quaternion(msg.q[1], msg.q[2], msg.q[3],
                                                            msg.q[0]))

    def on_manual_control(self, msg: Any, sender: Any = None) -> None:
        if msg.target not in (0, self.sysid()):
            return
        x, y, z, r, pitch, roll = manual_control_axes(msg)  # ValueError names a bad axis
        buttons = (msg.buttons | (getattr(msg, "buttons2", 0) or 0) << 16) & 0xFFFFFFFF
        got = self.vehicle.manual_control(x, y, z, r, buttons, time.monotonic(), pitch, roll)
        self.rc.from_manual(got.x, got.y, got.z, got.r, got.pitch, got.roll)

    def on_rc_override(self, msg: Any, sender: Any = None) -> None:
        """RC_CHANNELS_OVERRIDE as pilot input (ArduSub's channel map, ``rc_input.py``)."""
        if msg.target_system not in (0, self.sysid()):
            return
        raw = [getattr(msg, f"chan{i}_raw") for i in range(1, 19)]
        why = self.rc.override(raw)
        if why is not None:
            raise ValueError(why)
        self.vehicle.pilot_input(*self.rc.axes(), time.monotonic(), *self.rc.attitude_axes())
        self.vehicle.accessories.rc_input(self.rc.channels)
