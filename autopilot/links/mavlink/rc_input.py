"""Pilot input as RC channels, ArduSub's way: RC_CHANNELS_OVERRIDE in, RC_CHANNELS out.

ArduSub's input channel map (its ``RCMAP_*`` defaults): 1 pitch, 2 roll, 3 throttle (heave,
up above 1500), 4 yaw, 5 forward, 6 lateral, 7 camera pan, 8 camera tilt, 9 and 10 lights,
11 video switch; 1100 ... 1900 us, 1500 neutral. Forward, lateral, throttle and yaw become the
pilot's x, y, z, r (as MANUAL_CONTROL's axes); pitch and roll are kept and reported, but no
mode of this vehicle takes an attitude from the pilot. MANUAL_CONTROL is mirrored onto the same
channels (as ArduSub turns the joystick into overrides), so RC_CHANNELS always shows what the
pilot asks for.

Override values (MAVLink): UINT16_MAX = leave the channel as it is; 0 = release it (here:
neutral, there is no radio behind it); channels 9-18 ignore 0 as well. A value outside
800 ... 2200 us refuses the whole message with the reason.
"""

from __future__ import annotations

NEUTRAL = 1500
SPAN = 400.0  # us from neutral to full stick
N_CHANNELS = 11  # the ones ArduSub assigns
IGNORE = 0xFFFF
PITCH, ROLL, THROTTLE, YAW, FORWARD, LATERAL = range(6)  # 0-based channel indexes
VALID = (800, 2200)


class RcInput:
    def __init__(self) -> None:
        self.channels = [NEUTRAL] * 8 + [0] * (N_CHANNELS - 8)  # lights, video: off

    def override(self, raw: list[int]) -> str | None:
        """Apply RC_CHANNELS_OVERRIDE's 18 values; the reason when refused (nothing applied)."""
        new = list(self.channels)
        for i, v in enumerate(raw[:N_CHANNELS]):
            if v == IGNORE or (v == 0 and i >= 8):
                continue
            if v == 0:
                new[i] = NEUTRAL
                continue
            if not VALID[0] <= v <= VALID[1]:
                return f"channel {i + 1} value {v} us is not in {VALID[0]} ... {VALID[1]}"
            new[i] = v
        self.channels = new
        return None

    def from_manual(self, x: float, y: float, z: float, r: float) -> None:
        """MANUAL_CONTROL's axes (-1 ... 1, z + down) onto the channels."""
        for ch, value in ((FORWARD, x), (LATERAL, y), (THROTTLE, -z), (YAW, r)):
            self.channels[ch] = int(round(NEUTRAL + SPAN * value))

    def axes(self) -> tuple[float, float, float, float]:
        """The pilot's x (forward), y (right), z (down), r (yaw right), -1 ... 1."""
        def norm(ch: int) -> float:
            return max(-1.0, min(1.0, (self.channels[ch] - NEUTRAL) / SPAN))

        return norm(FORWARD), norm(LATERAL), -norm(THROTTLE), norm(YAW)

    def report(self) -> list[int]:
        """RC_CHANNELS' 18 values (UINT16_MAX: not used)."""
        return self.channels + [IGNORE] * (18 - N_CHANNELS)
