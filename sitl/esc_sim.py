"""Six simulated DroneCAN ESCs: RawCommand -> thrust (thrust curve), timeout, esc.Status.

A command applies until the next one; an ESC that hears none for ESC_TIMEOUT seconds of
simulation time stops its thruster, as real ESCs do. Status telemetry: rpm from thrust with
T ~ rpm^2 (rpm = rpm_max sign(T) sqrt(|T| / T_fs)), current with I ~ T^1.5 (actuator-disc power)
up to ESC_AMP_MAX at full thrust, the supply voltage, power rating 100 (|T| / T_fs)^1.5 %.
"""

from __future__ import annotations

import math

from autopilot.core.thrust_curve import thrusts_from_command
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
        # Python floats, not arrays: this runs on every lockstep step, where numpy's per-call
        # overhead on six numbers is most of the cost
        self._thrust = [0.0] * N_ESC
        self._last_cmd_t = [-math.inf] * N_ESC
        self.commands = 0
        self.timeouts = 0
        # an ESC that has never heard a command was never running: nothing to time out. (Counted
        # as a timeout, a real-time SITL whose first step comes before the autopilot's first
        # command reported 6 timeouts at t = 0 on a slow host, 12 in all after a kill.)
        self._timed_out = [True] * N_ESC

    def command(self, cmd: tuple[int, ...], t: float) -> None:
        """Apply a RawCommand heard at simulation time t (indices beyond len(cmd) unchanged)."""
        n = min(len(cmd), N_ESC)
        self._thrust[:n] = thrusts_from_command(cmd[:n], self.full_scale)
        self._last_cmd_t[:n] = [t] * n
        self._timed_out[:n] = [False] * n
        self.commands += 1

    def _stale(self, t: float) -> list[bool]:
        limit = self.timeout + 1e-9
        return [t - c > limit for c in self._last_cmd_t]

    def thrust(self, t: float) -> list[float]:
        """Thrusts (N) produced over the step starting at t; counts ESCs newly timed out."""
        stale = self._stale(t)
        for i, s in enumerate(stale):
            if s and not self._timed_out[i]:
                self.timeouts += 1
                self._timed_out[i] = True
        return [0.0 if s else T for s, T in zip(stale, self._thrust, strict=True)]

    def status(self, t: float) -> list[EscStatus]:
        """esc.Status of each ESC at t (a query: counts nothing)."""
        out = []
        for i, (stale, T) in enumerate(zip(self._stale(t), self._thrust, strict=True)):
            frac = 0.0 if stale else min(abs(T) / self.full_scale, 1.0)
            rpm = int(round(math.copysign(self.rpm_max * math.sqrt(frac), T)))
            out.append(EscStatus(
                error_count=0, voltage=self.voltage, current=self.amp_max * frac**1.5,
                temperature=298.15, rpm=rpm, power_rating_pct=int(round(100 * frac**1.5)),
                esc_index=i))
        return out
