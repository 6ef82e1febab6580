"""The standard-modes microservice (https://mavlink.io/en/services/standard_modes.html).

A ground station that knows nothing of this autopilot (QGroundControl with
``MAV_AUTOPILOT_GENERIC``) learns the modes by walking AVAILABLE_MODES with
``REQUEST_MESSAGE(AVAILABLE_MODES, param2 = index)``, 1 ... ``number_modes`` (0 = all at
once), reads CURRENT_MODE (sent on every change and at 0.5 Hz), and may set a standard mode
with ``MAV_CMD_DO_SET_STANDARD_MODE``. Custom modes are the HEARTBEAT's ArduSub numbers.

Advertised: the modes the vehicle flies (``modes.IMPLEMENTED``), each once, in ArduSub's
order. Standard equivalents, as ArduPilot maps its own modes: POSHOLD is POSITION_HOLD,
ALT_HOLD (depth hold) ALTITUDE_HOLD, AUTO MISSION, SURFACE LAND (ArduSub flies NAV_LAND as
SURFACE). The set never changes while running, so AVAILABLE_MODES_MONITOR is not streamed
(the protocol streams it only where the set can change); it can be requested, with seq 0.
"""

from __future__ import annotations

from typing import NamedTuple

from autopilot.links.mavlink.dialect import mavlink as m
from autopilot.vehicle.modes import IMPLEMENTED, Mode


class AdvertisedMode(NamedTuple):
    mode: Mode
    standard: int  # MAV_STANDARD_MODE, 0 = none
    name: str  # for custom modes; omitted (empty) for standard ones, as the protocol asks


_STANDARD = {
    Mode.POSHOLD: m.MAV_STANDARD_MODE_POSITION_HOLD,
    Mode.ALT_HOLD: m.MAV_STANDARD_MODE_ALTITUDE_HOLD,
    Mode.AUTO: m.MAV_STANDARD_MODE_MISSION,
    Mode.SURFACE: m.MAV_STANDARD_MODE_LAND,
}
_NAMES = {Mode.MANUAL: "Manual", Mode.STABILIZE: "Stabilize", Mode.GUIDED: "Guided"}

MODES: tuple[AdvertisedMode, ...] = tuple(
    AdvertisedMode(mode, _STANDARD.get(mode, m.MAV_STANDARD_MODE_NON_STANDARD),
                   "" if mode in _STANDARD else _NAMES.get(mode, mode.name.title()))
    for mode in sorted(IMPLEMENTED, key=lambda md: md.value))
BY_STANDARD = {a.standard: a.mode for a in MODES if a.standard}
MONITOR_SEQ = 0  # the advertised set never changes


def standard_of(mode: Mode) -> int:
    return _STANDARD.get(mode, m.MAV_STANDARD_MODE_NON_STANDARD)


def available_modes(index: int) -> list[object] | None:
    """AVAILABLE_MODES for ``index`` (1-based; 0 = every mode); None if there is no such."""
    n = len(MODES)
    if index == 0:
        picks = range(1, n + 1)
    elif 1 <= index <= n:
        picks = range(index, index + 1)
    else:
        return None
    return [m.MAVLink_available_modes_message(n, i, MODES[i - 1].standard,
                                              int(MODES[i - 1].mode), 0,
                                              MODES[i - 1].name.encode())
            for i in picks]


def current_mode(mode: Mode, intended: Mode | None) -> object:
    return m.MAVLink_current_mode_message(standard_of(mode), int(mode),
                                          0 if intended is None else int(intended))


def monitor() -> object:
    return m.MAVLink_available_modes_monitor_message(MONITOR_SEQ)
