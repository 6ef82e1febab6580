"""Thrust curve between thrust (N) and the DroneCAN RawCommand value (-8191 ... 8191).

Linear and symmetric: cmd = round(8191 T / T_fs), T = T_fs cmd / 8191, with the full scale
T_fs = THR_MAX (35 N by default). One step is 35 / 8191 = 4.3 mN, so the quantisation error of
a commanded thrust is at most 2.1 mN. A measured, asymmetric curve belongs here when a real
thruster is characterised; both the autopilot and the simulated ESCs use this module.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from autopilot.core.model import Vec

CMD_FULL_SCALE = 8191


def command_from_thrust(thrust: Vec | Sequence[float], full_scale: float) -> tuple[int, ...]:
    """round(8191 T / T_fs) clipped to full scale; a NaN thrust is a ValueError (never a
    command). Python floats, the hot path of every control step: round() is round-half-even
    as np.rint, so this equals np.rint(np.clip(thrust / full_scale, -1, 1) * 8191)."""
    values = thrust.tolist() if isinstance(thrust, np.ndarray) else thrust
    out = []
    for T in values:
        x = T / full_scale
        if x != x:
            raise ValueError("thrust is NaN")
        out.append(round((1.0 if x > 1.0 else -1.0 if x < -1.0 else x) * CMD_FULL_SCALE))
    return tuple(out)


def thrusts_from_command(cmd: Sequence[int], full_scale: float) -> list[float]:
    """T = T_fs c / 8191, c clipped to full scale; Python floats (the simulated ESCs use it
    every step)."""
    scale = full_scale / CMD_FULL_SCALE
    return [float(max(-CMD_FULL_SCALE, min(CMD_FULL_SCALE, c))) * scale for c in cmd]


def thrust_from_command(cmd: Sequence[int] | Vec, full_scale: float) -> Vec:
    """thrusts_from_command as an array."""
    values = cmd.tolist() if isinstance(cmd, np.ndarray) else cmd
    return np.array(thrusts_from_command(values, full_scale))
