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

from autopilot.core import dynamics as dyn
from autopilot.core.jit import njit_inline
from autopilot.core.model import Vec, VehicleModel

Arr = Vec  # float64 arrays (the compiled functions take float64 only)
Z, DRIVE, Z_LAST, HAVE_Z, HAVE_DRIVE = 0, 6, 12, 18, 19  # state vector
N_OBSERVER = 20


@njit_inline
def observer_estimate(m: Arr, lam: float, o: Arr, at: int, nu: Arr, dt: float) -> dyn.V6:
    """d_hat at this sample, advancing z over the interval dt since the last one:
    z[k] = z[k-1] + dt (-lam z[k-1] + lam drive[k-1]), d_hat = z + lam M nu. The observer's
    state is o[at:at + N_OBSERVER] (an offset, not a view: no reference to count)."""
    if o[at + HAVE_Z] == 0.0:
        for i in range(6):
            o[at + Z + i] = -lam * (m[dyn.MD + i] * nu[i])  # d_hat = 0 at the start
        o[at + HAVE_Z] = 1.0
    elif o[at + HAVE_DRIVE] != 0.0:
        for i in range(6):
            z = o[at + Z_LAST + i]
            o[at + Z + i] = z + dt * (-lam * z + lam * o[at + DRIVE + i])
    z = at + Z
    return (o[z] + lam * (m[dyn.MD] * nu[0]), o[z + 1] + lam * (m[dyn.MD + 1] * nu[1]),
            o[z + 2] + lam * (m[dyn.MD + 2] * nu[2]), o[z + 3] + lam * (m[dyn.MD + 3] * nu[3]),
            o[z + 4] + lam * (m[dyn.MD + 4] * nu[4]), o[z + 5] + lam * (m[dyn.MD + 5] * nu[5]))


@njit_inline
def observer_applied(m: Arr, lam: float, o: Arr, at: int, tr: dyn.Trig, nu: Arr,
                     tau_applied: dyn.V6 | Arr) -> None:
    """The generalised force the thrusters produce over the coming interval (B T after
    saturation): drive = n(eta, nu) - tau - lam M nu; ``tr`` = dynamics.trig(eta); the state
    o[at:at + N_OBSERVER] as in ``observer_estimate``."""
    n = dyn.nominal_forces(m, tr, nu)
    for i in range(6):
        o[at + DRIVE + i] = n[i] - tau_applied[i] - lam * (m[dyn.MD + i] * nu[i])
        o[at + Z_LAST + i] = o[at + Z + i]
    o[at + HAVE_DRIVE] = 1.0


class DisturbanceObserver:
    """One observer for Python callers (the control step keeps its state in its own state
    vector, ``autopilot.core.control``)."""

    def __init__(self, model: VehicleModel, bandwidth: float) -> None:
        self.m = dyn.model_vector(model)
        self.lam = float(bandwidth)
        self.o = np.zeros(N_OBSERVER)
        self.d_hat: Vec = np.zeros(6)

    def estimate(self, nu: Vec, dt: float) -> Vec:
        self.d_hat = np.array(observer_estimate(self.m, self.lam, self.o, 0,
                                                np.asarray(nu, dtype=float), float(dt)))
        return self.d_hat

    def applied(self, eta: Vec, nu: Vec, tau_applied: Vec) -> None:
        observer_applied(self.m, self.lam, self.o, 0, dyn.trig(np.asarray(eta, dtype=float)),
                         np.asarray(nu, dtype=float), np.asarray(tau_applied, dtype=float))
