"""Baseline: computed-torque PID on the same nominal model and mixer.

tau = G^-1 (eta_ddot_d - f + Kp e + Kd e_dot + Ki integral(e)), with f, G of ERRATA 6. With the
nominal model the closed loop of each axis is e_ddot + Kd e_dot + Kp e + Ki int(e) = 0. The
error of a step whose command the mixer clipped is not integrated (conditional-integration
anti-windup, as PX4's rate controllers do with the allocator's saturation flags).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.core.antsmc import tracking_errors
from autopilot.core.model import J, Vec, VehicleModel
from autopilot.core.reference import Reference


@dataclass(frozen=True)
class PidGains:
    Kp: Vec  # 1/s^2
    Ki: Vec  # 1/s^3
    Kd: Vec  # 1/s


class ComputedTorquePid:
    name = "pid"

    def __init__(self, model: VehicleModel, gains: PidGains) -> None:
        self.model = model
        self.gains = gains
        self.integral: Vec = np.zeros(6)
        self._pending: Vec | None = None  # error of the last update, integrated at the next
        self.K1_k: Vec = np.full(6, np.nan)  # no adaptive gain: logged as NaN
        self.s: Vec = np.full(6, np.nan)  # no sliding variable: logged as NaN

    def set_model(self, model: VehicleModel, gains: PidGains) -> None:
        """New model and gains (parameters changed); the integral keeps its value."""
        self.model = model
        self.gains = gains

    def update(self, eta: Vec, nu: Vec, ref: Reference, dt: float, saturated: bool = False) -> Vec:
        """tau for this sample; ``dt`` is the time since the previous update and ``saturated``
        says whether the previous command was clipped (then its error is not integrated)."""
        if self._pending is not None and not saturated:
            self.integral = self.integral + dt * self._pending
        e, e_dot = tracking_errors(eta, J(eta) @ nu, ref)
        self._pending = e
        g = self.gains
        v = ref.eta_ddot + g.Kp * e + g.Kd * e_dot + g.Ki * self.integral
        f, G = self.model.inertial_dynamics(eta, nu)
        return np.linalg.solve(G, v - f)
