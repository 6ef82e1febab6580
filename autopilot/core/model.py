"""VTec U-IV 6-DOF model: eqs. (1)-(15) of the paper, read through ERRATA 1-7.

Conventions (ERRATA header): NED inertial frame, body x forward / y starboard / z down,
``eta = [x, y, z, phi, theta, psi]`` (inertial), ``nu = [u, v, w, p, q, r]`` (body), SI units,
radians. Everything here is pure: parameters come in as a frozen :class:`VehicleModel`.

Test oracles: the numpy matrices here (``rotation_matrix``, ``euler_rate_matrix``, ``J``,
``J_inv``, ``J_dot``, and ``VehicleModel``'s ``C_RB``, ``C_A``, ``C``, ``D``, ``g``,
``inertial_dynamics``, ``disturbance``) are the readable form of the equations, kept for the
tests to check ``autopilot.core.dynamics`` against (tests/test_model.py, tests/oracle.py). No
run path calls them: the autopilot, the SITL, ``uuv-sim`` and the links use the compiled
scalar functions of ``dynamics`` (``R_matrix``, ``eta_dot``, ``euler_rates``, ...). What runs
from here is ``VehicleModel``'s parameters and ``M``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.floating[Any]]
Mat = NDArray[np.floating[Any]]


def skew(a: Vec) -> Mat:
    """Cross-product matrix S(a), so that S(a) b = a x b (Fossen 2011, eq. (2.10))."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rotation_matrix(phi: float, theta: float, psi: float) -> Mat:
    """R(Theta) body -> NED, eq. (4) (zyx convention, Fossen 2011 eq. (2.18))."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> Mat:
    """T(Theta), eq. (5): Euler angle rates from body rates. Singular at theta = +-pi/2."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array(
        [
            [1.0, sphi * tth, cphi * tth],
            [0.0, cphi, -sphi],
            [0.0, sphi / cth, cphi / cth],
        ]
    )


def J(eta: Vec) -> Mat:
    """J(eta) = blockdiag(R, T), eq. (3)."""
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_matrix(eta[3], eta[4], eta[5])
    out[3:, 3:] = euler_rate_matrix(eta[3], eta[4])
    return out


def J_inv(eta: Vec) -> Mat:
    """J(eta)^-1 = blockdiag(R^T, T^-1); T^-1 in closed form (Fossen 2011 eq. (2.31))."""
    phi, theta = eta[3], eta[4]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_matrix(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = np.array(
        [[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]]
    )
    return out


def J_dot(eta: Vec, nu: Vec) -> Mat:
    """Analytic time derivative of J(eta) along eta_dot = J(eta) nu.

    R_dot = R S(omega) (Fossen 2011 eq. (2.56)); T_dot = dT/dphi * phi_dot + dT/dtheta * theta_dot
    with [phi_dot, theta_dot, psi_dot] = T omega.
    """
    phi, theta = eta[3], eta[4]
    omega = nu[3:]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth, tth = math.cos(theta), math.sin(theta), math.tan(theta)
    T = euler_rate_matrix(phi, theta)
    phi_dot, theta_dot = T[0] @ omega, T[1] @ omega
    dT_dphi = np.array(
        [[0.0, cphi * tth, -sphi * tth], [0.0, -sphi, -cphi], [0.0, cphi / cth, -sphi / cth]]
    )
    c2 = cth * cth
    dT_dtheta = np.array(
        [[0.0, sphi / c2, cphi / c2], [0.0, 0.0, 0.0], [0.0, sphi * sth / c2, cphi * sth / c2]]
    )
    out = np.zeros((6, 6))
    out[:3, :3] = rotation_matrix(eta[3], eta[4], eta[5]) @ skew(omega)
    out[3:, 3:] = dT_dphi * phi_dot + dT_dtheta * theta_dot
    return out


@dataclass(frozen=True)
class VehicleModel:
    """Physical parameters of Table 1 (ERRATA 1, 3, 4).

    ``added_mass`` holds the magnitudes |X_u_dot|, |Y_v_dot|, |Z_w_dot|, |K_p_dot|, |M_q_dot|,
    |N_r_dot| as Table 1 prints them (ERRATA 1). ``lin_damping`` and ``quad_damping`` are the
    printed signed derivatives X_u ... N_r and X_|u|u ... N_|r|r used in eq. (8).
    """

    mass: float
    inertia: tuple[float, float, float]
    added_mass: tuple[float, float, float, float, float, float]
    lin_damping: tuple[float, float, float, float, float, float]
    quad_damping: tuple[float, float, float, float, float, float]
    weight: float
    buoyancy: float
    r_bz: float
    height: float = 0.36  # m, hull height (Table 1), for the free surface
    free_surface: bool = True  # plant: buoyancy falls above z = 0 (the paper has no surface)
    M: Mat = field(init=False, repr=False, compare=False)
    M_inv: Mat = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rigid = np.array([self.mass] * 3 + list(self.inertia))
        M = np.diag(rigid + np.array(self.added_mass))  # eq. (6) with ERRATA 1
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "M_inv", np.diag(1.0 / np.diag(M)))

    # -- eq. (7) split into rigid-body and added-mass parts (ERRATA 2, 7) -----------------
    def C_RB(self, nu: Vec) -> Mat:
        """Rigid-body Coriolis/centripetal matrix, CG at the origin (Fossen 2011 eq. (3.57))."""
        a = self.mass * nu[:3]
        b = np.asarray(self.inertia) * nu[3:]
        return _coriolis_from_momenta(a, b)

    def C_A(self, nu_r: Vec) -> Mat:
        """Added-mass Coriolis matrix of the relative velocity (Fossen 2011 eq. (6.43))."""
        am = np.asarray(self.added_mass)
        return _coriolis_from_momenta(am[:3] * nu_r[:3], am[3:] * nu_r[3:])

    def C(self, nu: Vec) -> Mat:
        """C(nu) = C_RB(nu) + C_A(nu), eq. (7) with ERRATA 2 (rotational block -S(b))."""
        Mdiag = np.diag(self.M)
        return _coriolis_from_momenta(Mdiag[:3] * nu[:3], Mdiag[3:] * nu[3:])

    def D(self, nu: Vec) -> Mat:
        """Damping, eq. (8) with the printed signs (ERRATA 3)."""
        return np.diag(self.damping_diag(nu))

    def damping_diag(self, nu: Vec) -> Vec:
        return -(np.asarray(self.lin_damping) + np.asarray(self.quad_damping) * np.abs(nu))

    def g(self, eta: Vec, submerged: float = 1.0) -> Vec:
        """Restoring forces, eq. (9) with the yaw row 0 (ERRATA 4).

        ``submerged`` scales the buoyancy (the free surface of the plant, ``submerged_fraction``);
        the controller's nominal model always uses 1.
        """
        phi, theta = eta[3], eta[4]
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(theta), math.sin(theta)
        B = self.buoyancy * submerged
        wb = self.weight - B
        return np.array(
            [
                wb * sth,
                -wb * cth * sphi,
                -wb * cth * cphi,
                -self.r_bz * B * cth * sphi,
                -self.r_bz * B * sth,
                0.0,
            ]
        )

    def inertial_dynamics(self, eta: Vec, nu: Vec) -> tuple[Vec, Mat]:
        """f and G of eta_ddot = f + G tau (ERRATA 6; the paper's (12), (22), (23)).

        f = J M^-1 (-C(nu) nu - D(nu) nu - g(eta)) + J_dot nu,  G = J M^-1  (= M_bar^-1, eq. (13)).
        This is the nominal model the controller knows: no current.
        """
        Jm = J(eta)
        G = Jm @ self.M_inv
        rhs = -self.C(nu) @ nu - self.damping_diag(nu) * nu - self.g(eta)
        f = G @ rhs + J_dot(eta, nu) @ nu
        return f, G

    def disturbance(self, nu_c: Vec) -> Vec:
        """gamma = C_A(nu_c) nu_c + D(nu_c) nu_c, eq. (20): for reporting only (ERRATA 7)."""
        return self.C_A(nu_c) @ nu_c + self.damping_diag(nu_c) * nu_c


def _coriolis_from_momenta(a: Vec, b: Vec) -> Mat:
    """[[0, -S(a)], [-S(a), -S(b)]] (Fossen 2011 eq. (3.56)/(6.43); ERRATA 2)."""
    Sa = skew(a)
    out = np.zeros((6, 6))
    out[:3, 3:] = -Sa
    out[3:, :3] = -Sa
    out[3:, 3:] = -skew(b)
    return out
