"""The physical limit of a run: when could any controller have held the reference at all?

At each step, the generalised force that flying the reference exactly would take against the
current is tau* = M nu_dot_d + C_RB(nu_d) nu_d + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta_d), with
nu_d = J(eta_d)^-1 eta_dot_d, nu_dot_d = J^-1 (eta_ddot_d - J_dot nu_d) and nu_r = nu_d - nu_c
(the body current at the reference pose). B is square and invertible, so the thrusts that
produce tau* are unique, T* = B^-1 tau*, and the step is physically possible iff every
|T*_i| <= THR_MAX. Where it is not, the current's drag exceeds what the thrusters can produce
in that direction, and tracking error there measures physics, not control quality.

Where the heading is free, the same test at every heading of a grid (the reference's
position and motion, the heading replaced) tells whether any heading would have made holding
possible: ``infeasible_at_every_heading``.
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


def infeasible_at_every_heading(model: VehicleModel, geom: ThrusterGeometry, eta_d: Vec,
                                eta_dot_d: Vec, eta_ddot_d: Vec, vc_ned: Vec,
                                n_headings: int = 36) -> NDArray[np.bool_]:
    """(N,) True where no heading of an n_headings grid (with no yaw motion) would have made
    the reference holdable: the current's drag beats the thrusters whichever way the vehicle
    faces."""
    out = np.ones(len(eta_d), dtype=bool)
    for psi in np.arange(n_headings) * (2.0 * np.pi / n_headings):
        e, ed, edd = eta_d.copy(), eta_dot_d.copy(), eta_ddot_d.copy()
        e[:, 5], ed[:, 5], edd[:, 5] = psi, 0.0, 0.0
        todo = np.flatnonzero(out)
        if not len(todo):
            break
        out[todo] = infeasible_steps(model, geom, e[todo], ed[todo], edd[todo], vc_ned[todo])
    return out


def holding_load(model: VehicleModel, geom: ThrusterGeometry, vc_ned: Vec, headings: Vec
                 ) -> Vec:
    """Per heading (level, at rest): the largest |thrust| that holding station against the
    current takes, max_i |B^-1 tau(psi)|_i with tau = D(nu_r) nu_r + C_A(nu_r) nu_r + g and
    nu_r = -[R(psi)^T v_c; 0] (eq. (19) at rest)."""
    c, s = np.cos(headings), np.sin(headings)
    vx, vy, vz = vc_ned
    vr = -np.stack([c * vx + s * vy, -s * vx + c * vy, np.full_like(c, vz)], axis=1)
    lin, quad = np.asarray(model.lin_damping[:3]), np.asarray(model.quad_damping[:3])
    force = -(lin + quad * np.abs(vr)) * vr  # D(nu_r) nu_r
    # C_A(nu_r) nu_r at zero rate: no force, the Munk moment v_r x (A11 v_r)
    moment = np.cross(vr, np.asarray(model.added_mass[:3]) * vr)
    tau = np.concatenate([force, moment], axis=1) + model.g(np.zeros(6))
    return np.abs(tau @ geom.B_inv.T).max(axis=1)
