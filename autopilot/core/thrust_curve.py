"""Thrust curve between thrust (N) and the DroneCAN RawCommand value (-8191 ... 8191).

Linear and symmetric: cmd = round(8191 T / T_fs), T = T_fs cmd / 8191, with the full scale
T_fs = THR_MAX (35 N by default). One step is 35 / 8191 = 4.3 mN, so the quantisation error of
a commanded thrust is at most 2.1 mN. A measured, asymmetric curve belongs here when a real
thruster is characterised; both the autopilot and the simulated ESCs use this module.
"""

from __future__ import annotations

import numpy as np

from autopilot.core.model import Vec

CMD_FULL_SCALE = 8191


def command_from_thrust(thrust: Vec, full_scale: float) -> tuple[int, ...]:
    cmd = np.rint(np.clip(thrust / full_scale, -1.0, 1.0) * CMD_FULL_SCALE)
    return tuple(int(c) for c in cmd)


def thrust_from_command(cmd: tuple[int, ...] | Vec, full_scale: float) -> Vec:
    c = np.clip(np.asarray(cmd, dtype=float), -CMD_FULL_SCALE, CMD_FULL_SCALE)
    return c * (full_scale / CMD_FULL_SCALE)
