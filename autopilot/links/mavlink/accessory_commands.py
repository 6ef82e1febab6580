"""The accessory commands, ArduPilot's semantics (``AP_ServoRelayEvents``, ``AP_Gripper``):

* DO_SET_SERVO: param1 the output (7-16; 1-6 are the thrusters), param2 the pulse (us). Only an
  output that is disabled, RC pass-through, the gripper or an RC input may be set; one driven by
  lights, the camera tilt or an actuator is "already in use". FAILED when refused, as ArduPilot.
* DO_SET_RELAY: param1 the relay (0-based, as ArduPilot), param2 1 on, 0 off, else toggle.
  FAILED for a relay without ``RELAYn_PIN``.
* DO_GRIPPER: param2 0 release, 1 grab (param1, the instance, is ignored as ArduPilot).
* DO_MOTOR_TEST: ``vehicle/motor_test.py``; DENIED for parameters out of range,
  TEMPORARILY_REJECTED while armed or without ESC status.
"""

from __future__ import annotations

from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.vehicle.surface import VehicleSurface

ACCESSORY_COMMANDS = frozenset({m.MAV_CMD_DO_SET_SERVO, m.MAV_CMD_DO_SET_RELAY,
                                m.MAV_CMD_DO_GRIPPER, m.MAV_CMD_DO_MOTOR_TEST})
_NOT_NOW = ("disarm first", "not all ESCs reporting")


def _index(v: float) -> int | None:
    return int(v) if v == v and float(v).is_integer() else None


def accessory_command(v: VehicleSurface, cmd: int, p: list[float], wall: float
                      ) -> tuple[int, str | None]:
    """(MAV_RESULT, the reason to say) for one of ``ACCESSORY_COMMANDS``."""
    acc = v.accessories
    if cmd == m.MAV_CMD_DO_SET_SERVO:
        n = _index(p[0])
        why = f"output {p[0]:g} is not an output number" if n is None else \
            acc.set_servo(n, p[1])
        return (m.MAV_RESULT_ACCEPTED, None) if why is None else \
            (m.MAV_RESULT_FAILED, f"Servo: {why}")
    if cmd == m.MAV_CMD_DO_SET_RELAY:
        n = _index(p[0])
        why = f"relay {p[0]:g} is not a relay number" if n is None else acc.set_relay(n, p[1])
        return (m.MAV_RESULT_ACCEPTED, None) if why is None else \
            (m.MAV_RESULT_FAILED, f"Relay: {why}")
    if cmd == m.MAV_CMD_DO_GRIPPER:
        if p[1] not in (0.0, 1.0):
            return m.MAV_RESULT_FAILED, f"Gripper: action {p[1]:g} is neither 0 (release) " \
                "nor 1 (grab)"
        why = acc.grip("grab" if p[1] == 1.0 else "release")
        return (m.MAV_RESULT_ACCEPTED, None) if why is None else \
            (m.MAV_RESULT_FAILED, f"Gripper: {why}")
    assert cmd == m.MAV_CMD_DO_MOTOR_TEST
    why = v.start_motor_test(p, wall)
    if why is None:
        return m.MAV_RESULT_ACCEPTED, None
    result = m.MAV_RESULT_TEMPORARILY_REJECTED if why in _NOT_NOW else m.MAV_RESULT_DENIED
    return result, f"Motor test: {why}"
