"""The physical limit of a run: when could any controller have held the reference at all?

At each step, the generalised force that flying the reference exactly would take against the
current is tau* = M nu_dot_d + C_RB(nu_d) nu_d + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta_d), with
nu_d = J(eta_d)^-1 eta_dot_d, nu_dot_d = J^-1 (eta_ddot_d - J_dot nu_d) and nu_r = nu_d - nu_c
(the body current at the reference pose). B is square and invertible, so the thrusts that
produce tau* are unique, T* = B^-1 tau*, and the step is physically possible iff every
|T*_i| <= THR_MAX. Where it is not, the current's drag exceeds what the thrusters can produce
in that direction, and tracking error there measures physics, not control quality.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.model import J_dot, J_inv, Vec, VehicleModel
from autopilot.core.plant import body_current


def infeasible_steps(model: VehicleModel, geom: ThrusterGeometry, eta_d: Vec,
                     eta_dot_d: Vec, eta_ddot_d: Vec, vc_ned: Vec) -> NDArray[np.bool_]:
    """(N,) True where the reference could not be held against the current with any thrusts."""
    out = np.zeros(len(eta_d), dtype=bool)
    lim = geom.thrust_max
    for k, (e, ed, edd, vc) in enumerate(zip(eta_d, eta_dot_d, eta_ddot_d, vc_ned,
                                             strict=True)):
        Ji = J_inv(e)
        nu = Ji @ ed
        nu_dot = Ji @ (edd - J_dot(e, nu) @ nu)
        nu_r = nu - body_current(e, vc)
        tau = (model.M @ nu_dot + model.C_RB(nu) @ nu + model.C_A(nu_r) @ nu_r
               + model.damping_diag(nu_r) * nu_r + model.g(e))
        out[k] = np.abs(geom.B_inv @ tau).max() > lim
    return out
