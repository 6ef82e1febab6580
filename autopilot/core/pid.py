"""Baseline: computed-torque PID on the same nominal model and mixer.

tau = G^-1 (eta_ddot_d - f + Kp e + Kd e_dot + Ki integral(e)), with f, G of ERRATA 6. With the
nominal model the closed loop of each axis is e_ddot + Kd e_dot + Kp e + Ki int(e) = 0. The
integral is frozen while the mixer saturated on the previous step (conditional-integration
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
        self.K1_k: Vec = np.full(6, np.nan)  # no adaptive gain: logged as NaN
        self.s: Vec = np.full(6, np.nan)  # no sliding variable: logged as NaN

    def update(self, eta: Vec, nu: Vec, ref: Reference, dt: float, saturated: bool = False) -> Vec:
        e, e_dot = tracking_errors(eta, J(eta) @ nu, ref)
        g = self.gains
        v = ref.eta_ddot + g.Kp * e + g.Kd * e_dot + g.Ki * self.integral
        f, G = self.model.inertial_dynamics(eta, nu)
        if not saturated:
            self.integral = self.integral + dt * e
        return np.linalg.solve(G, v - f)
