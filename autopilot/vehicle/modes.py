"""Flight modes in ArduSub numbering (the HEARTBEAT custom_mode; pymavlink/MAVProxy name them),
and the decoding of mode requests from ArduPilot-style and PX4-style clients.

DO_SET_MODE carries (param2, param3). pymavlink/MAVProxy send (ArduSub number, 0); MAVSDK,
for a generic autopilot, sends PX4 (main mode, sub mode) pairs. The pairs collide where the
sub mode is 0. Resolution, in order:

1. sub mode != 0: a PX4 pair. (4, 3) Hold -> POSHOLD, (4, 4) Mission -> AUTO, (4, 5) RTL ->
   RTL (GUIDED to home), (4, 6) Land -> SURFACE; other sub modes are refused.
2. sub mode == 0 and param2 is an ArduSub mode number (0 STABILIZE, 1 ACRO, 2 ALT_HOLD,
   3 AUTO, 4 GUIDED, 7 CIRCLE, 9 SURFACE, 16 POSHOLD, 19 MANUAL): that ArduSub mode. So PX4's
   (1, 0) Manual, (3, 0) Posctl and (7, 0) Stabilized arrive as ACRO, AUTO and CIRCLE; (2, 0)
   Altctl and ALT_HOLD mean the same.
3. otherwise PX4 main modes: (6, 0) Offboard -> GUIDED; anything else is refused.

SET_MODE (message 11) carries a 32-bit custom_mode: ArduSub numbers as they are, PX4's
encoding (main << 16 | sub << 24) is recognised by its size.
"""

from __future__ import annotations

from enum import IntEnum


class Mode(IntEnum):
    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    CIRCLE = 7
    SURFACE = 9
    POSHOLD = 16
    MANUAL = 19


IMPLEMENTED = {Mode.MANUAL, Mode.STABILIZE, Mode.ACRO, Mode.ALT_HOLD, Mode.POSHOLD,
               Mode.GUIDED, Mode.SURFACE, Mode.AUTO}
CLOSED_LOOP = {Mode.STABILIZE, Mode.ACRO, Mode.ALT_HOLD, Mode.POSHOLD, Mode.GUIDED,
               Mode.SURFACE, Mode.AUTO}
POSITION_MODES = (Mode.POSHOLD, Mode.GUIDED, Mode.AUTO)  # they hold or fly a position
RTL = "RTL"  # not a custom mode of its own: GUIDED with the home position as target

_PX4_AUTO: dict[int, Mode | str] = {3: Mode.POSHOLD, 4: Mode.AUTO, 5: RTL, 6: Mode.SURFACE}


class ModeRequestError(ValueError):
    pass


def decode_do_set_mode(param2: float, param3: float) -> Mode | str:
    """Mode (or RTL) asked for by DO_SET_MODE; ModeRequestError names what is not understood."""
    if not (param2 == param2 and float(param2).is_integer()):
        raise ModeRequestError(f"mode {param2!r} is not a mode number")
    main = int(param2)
    sub = 0 if param3 != param3 else int(param3)  # NaN = unset (MAVSDK)
    if sub != 0:
        if main == 4 and sub in _PX4_AUTO:
            found: Mode | str = _PX4_AUTO[sub]
            return found
        raise ModeRequestError(f"PX4 mode ({main}, {sub}) is not supported")
    if main in {m.value for m in Mode}:
        return Mode(main)
    if main == 6:
        return Mode.GUIDED
    raise ModeRequestError(f"mode {main} is not a mode of this vehicle")


def decode_set_mode(custom_mode: int) -> Mode | str:
    """SET_MODE's custom_mode: ArduSub numbers, or PX4's main << 16 | sub << 24."""
    if custom_mode >= 1 << 16:
        return decode_do_set_mode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
    return decode_do_set_mode(custom_mode, 0)
