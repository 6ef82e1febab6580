"""Six simulated DroneCAN ESCs: RawCommand -> thrust (thrust curve), timeout, esc.Status.

A command applies until the next one; an ESC that hears none for ESC_TIMEOUT seconds of
simulation time stops its thruster, as real ESCs do. Status telemetry: rpm from thrust with
T ~ rpm^2 (rpm = rpm_max sign(T) sqrt(|T| / T_fs)), current with I ~ T^1.5 (actuator-disc power)
up to ESC_AMP_MAX at full thrust, the supply voltage, power rating 100 (|T| / T_fs)^1.5 %.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.model import Vec
from autopilot.core.thrust_curve import thrust_from_command
from autopilot.links.dronecan.messages import EscStatus
from autopilot.vehicle.param_registry import ParamSet

N_ESC = 6


class EscBank:
    def __init__(self, params: ParamSet) -> None:
        self.full_scale = params["THR_MAX"]
        self.timeout = params["ESC_TIMEOUT"]
        self.rpm_max = params["ESC_RPM_MAX"]
        self.voltage = params["ESC_VOLT"]
        self.amp_max = params["ESC_AMP_MAX"]
        self._thrust = np.zeros(N_ESC)
        self._last_cmd_t = np.full(N_ESC, -math.inf)
        self.commands = 0
        self.timeouts = 0
        self._timed_out = np.zeros(N_ESC, dtype=bool)

    def command(self, cmd: tuple[int, ...], t: float) -> None:
        """Apply a RawCommand heard at simulation time t (indices beyond len(cmd) unchanged)."""
        n = min(len(cmd), N_ESC)
        self._thrust[:n] = thrust_from_command(cmd[:n], self.full_scale)
        self._last_cmd_t[:n] = t
        self._timed_out[:n] = False
        self.commands += 1

    def thrust(self, t: float) -> Vec:
        """Thrusts (N) produced over the step starting at t."""
        stale = (t - self._last_cmd_t) > self.timeout + 1e-9
        newly = stale & ~self._timed_out
        if newly.any():
            self.timeouts += int(newly.sum())
            self._timed_out |= newly
        return np.where(stale, 0.0, self._thrust)

    def status(self, t: float) -> list[EscStatus]:
        out = []
        for i, T in enumerate(self.thrust(t)):
            frac = min(abs(T) / self.full_scale, 1.0)
            rpm = int(round(math.copysign(self.rpm_max * math.sqrt(frac), T)))
            out.append(EscStatus(
                error_count=0, voltage=self.voltage, current=self.amp_max * frac**1.5,
                temperature=298.15, rpm=rpm, power_rating_pct=int(round(100 * frac**1.5)),
                esc_index=i))
        return out
