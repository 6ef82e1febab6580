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

from autopilot.core import dynamics as dyn
from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.jit import njit
from autopilot.core.model import Vec, VehicleModel


@njit
def _infeasible(m: Vec, Binv: Vec, lim: float,
                eta_d: Vec, eta_dot_d: Vec,
                eta_ddot_d: Vec, vc_ned: Vec,
                out: NDArray[np.bool_]) -> None:
    nu, x, nd = np.empty(6), np.empty(6), np.empty(6)
    zero = np.zeros(6)
    for k in range(eta_d.shape[0]):
        tr = dyn.trig(eta_d[k])
        b = dyn.J_inv_mul(tr, eta_dot_d[k])  # nu_d = J^-1 eta_dot_d
        for i in range(6):
            nu[i] = b[i]
        jd = dyn.J_dot_nu_parts(tr, nu)
        R = dyn.rotation(tr[0], tr[1], tr[2], tr[3], tr[4], tr[5])
        for i in range(3):
            x[i] = eta_ddot_d[k, i] - (R[3 * i] * jd[0] + R[3 * i + 1] * jd[1]
                                       + R[3 * i + 2] * jd[2])
            x[3 + i] = eta_ddot_d[k, 3 + i] - jd[3 + i]
        tau = dyn.force_for_acceleration(m, tr, dyn.take6(x, 0))  # M J^-1 (eta_ddot_d - J_dot nu)
        dyn.nu_dot(m, tr, eta_d[k, 2], nu, zero, vc_ned[k], nd)  # -M^-1 (C nu + D nu + g)
        worst = 0.0
        for j in range(6):
            t = 0.0
            for i in range(6):
                t += Binv[j, i] * (tau[i] - m[dyn.MD + i] * nd[i])
            worst = max(worst, abs(t))
        out[k] = worst > lim


def infeasible_steps(model: VehicleModel, geom: ThrusterGeometry, eta_d: Vec,
                     eta_dot_d: Vec, eta_ddot_d: Vec, vc_ned: Vec) -> NDArray[np.bool_]:
    """(N,) True where the reference could not be held against the current with any thrusts:
    tau* = M nu_dot_d - M nu_dot(eta_d, nu_d, tau = 0, v_c), the plant's eq. (19) solved for
    tau (fully submerged), and T* = B^-1 tau*."""
    m = dyn.model_vector(model)
    m[dyn.FREE_SURFACE] = 0.0

    def f(a: Vec) -> Vec:
        return np.ascontiguousarray(a, dtype=float)

    out = np.zeros(len(eta_d), dtype=np.bool_)
    _infeasible(m, geom.B_inv, float(geom.thrust_max), f(eta_d), f(eta_dot_d), f(eta_ddot_d),
                f(vc_ned), out)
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
    current takes, max_i |B^-1 tau(psi)|_i with tau = C_A(nu_r) nu_r + D(nu_r) nu_r + g and
    nu_r = -[R(psi)^T v_c; 0]: eq. (19) at rest solved for tau."""
    m = dyn.model_vector(model)
    m[dyn.FREE_SURFACE] = 0.0
    out = np.empty(len(headings))
    zero, nd, vc = np.zeros(6), np.empty(6), np.ascontiguousarray(vc_ned, dtype=float)
    for k, psi in enumerate(np.asarray(headings, dtype=float)):
        eta = np.array([0.0, 0.0, 0.0, 0.0, 0.0, psi])
        dyn.nu_dot(m, dyn.trig(eta), 0.0, zero, zero, vc, nd)
        out[k] = np.abs(geom.B_inv @ (-np.diag(model.M) * nd)).max()  # tau = -M nu_dot(tau=0)
    return out


def infeasible_at_every_tilt(model: VehicleModel, geom: ThrusterGeometry, eta_d: Vec,
                             eta_dot_d: Vec, eta_ddot_d: Vec, vc_ned: Vec, tilt_max: float,
                             step: float = 0.0873) -> NDArray[np.bool_]:
    """(N,) True where no roll and pitch within +-tilt_max (rad; a grid of ``step``, 5 degrees
    by default, held still: no roll or pitch motion) would have made the reference holdable,
    the heading kept the reference's: the tilt authority's physical limit (issue 18). The
    tilted pose changes the body current, the restoring moment of (9) and the body frame the
    inertial force is produced in; ``infeasible_steps`` on each tilt of the grid."""
    n = max(1, int(round(tilt_max / step)))
    grid = np.linspace(-tilt_max, tilt_max, 2 * n + 1)
    # level first, then outward: most steps are settled by the first few poses
    poses = sorted(((phi, theta) for phi in grid for theta in grid),
                   key=lambda a: (abs(a[0]) + abs(a[1]), a))
    out = np.ones(len(eta_d), dtype=bool)
    for phi, theta in poses:
        todo = np.flatnonzero(out)
        if not len(todo):
            break
        e, ed, edd = eta_d[todo].copy(), eta_dot_d[todo].copy(), eta_ddot_d[todo].copy()
        e[:, 3], e[:, 4] = phi, theta
        ed[:, 3:5], edd[:, 3:5] = 0.0, 0.0
        out[todo] = infeasible_steps(model, geom, e, ed, edd, vc_ned[todo])
    return out
