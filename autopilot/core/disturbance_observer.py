"""Nonlinear disturbance observer for the lumped generalised force the nominal model misses.

The nominal model (no current) is M nu_dot = tau - n(eta, nu) with n = C(nu) nu + D(nu) nu +
g(eta). Whatever the water current adds (drag and added-mass Coriolis of the relative
velocity, eq. (20)) and whatever the model gets wrong appears as d in M nu_dot = tau - n + d.
With the observer state z and d_hat = z + lam M nu (Chen, Ballance, Gawthrop and O'Reilly,
"A nonlinear disturbance observer for robotic manipulators", IEEE Trans. Ind. Electron. 47(4),
2000):

    z_dot = -lam z + lam (n(eta, nu) - tau - lam M nu)   =>   d_hat_dot = lam (d - d_hat),

so d_hat follows d through a first-order low pass of bandwidth lam (rad/s) without
differentiating nu. ``tau`` must be what the thrusters really produced (B T after
saturation), or the observer would count the missing thrust as a disturbance. Integrated by
forward Euler over each sample interval, like K1. Fed forward as tau - d_hat, it lets the
sliding-mode terms handle only what is left: the estimation error, not the whole current.
"""

from __future__ import annotations

import numpy as np

from autopilot.core.model import Vec, VehicleModel


class DisturbanceObserver:
    def __init__(self, model: VehicleModel, bandwidth: float) -> None:
        self.model = model
        self.lam = bandwidth
        self.z: Vec | None = None
        self.d_hat: Vec = np.zeros(6)
        self._last: tuple[Vec, Vec] | None = None  # (n - tau - lam M nu, z) of the last sample

    def nominal(self, eta: Vec, nu: Vec) -> Vec:
        m = self.model
        return m.C(nu) @ nu + m.damping_diag(nu) * nu + m.g(eta)

    def estimate(self, nu: Vec, dt: float) -> Vec:
        """d_hat at this sample (advancing z over the interval dt since the last one)."""
        lam, M = self.lam, self.model.M
        if self.z is None:
            self.z = -lam * (M @ nu)  # d_hat = 0 at the start
        elif self._last is not None:
            drive, z = self._last
            self.z = z + dt * (-lam * z + lam * drive)
        self.d_hat = self.z + lam * (M @ nu)
        return self.d_hat

    def applied(self, eta: Vec, nu: Vec, tau_applied: Vec) -> None:
        """The generalised force the thrusters produce over the coming interval."""
        assert self.z is not None
        self._last = (self.nominal(eta, nu) - tau_applied - self.lam * (self.model.M @ nu),
                      self.z)
