"""The model's equations as compiled scalar functions: kinematics (1), the plant (19), the
nominal dynamics f of the controller (ERRATA 6), the reported disturbance gamma (20) and the
integrators (ERRATA 13).

One implementation, used by every path (autopilot, ``uuv-sitl``, ``uuv-sim``, campaigns):
plain functions over float64 arrays, compiled by numba where available (``autopilot.core.jit``).
The model enters as one float64 vector, ``model_vector(VehicleModel)``, indexed by the
constants below. Small vectors inside are tuples of floats (no allocation in the compiled
loops). The matrices are written out:

* C(nu) nu = [w x a; v x a + w x b] with a = M_lin v, b = M_rot w (the -S(.) blocks of
  ERRATA 2 applied to nu), and C_RB, C_A likewise (ERRATA 7); D(nu) nu elementwise (eq. (8));
* J^-1 in closed form (R^T, and T^-1 of Fossen 2011 eq. (2.31)) instead of a linear solve.

The readable numpy matrices of ``model.py`` (rotation_matrix, J, euler_rate_matrix, C_RB, C_A,
D, J_dot, ...) are the test oracle of these functions (tests/test_model.py,
tests/test_numerics.py); no run uses them. Numpy callers use these functions too (``R_matrix``,
``eta_dot``, ``euler_rates``, ``J_inv_mul``).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.jit import njit, njit_inline
from autopilot.core.model import Vec, VehicleModel

Arr = Vec  # float64 arrays (the compiled functions take float64 only)

# model vector layout
MD = 0  # diag(M), 6: eq. (6) with ERRATA 1
INERTIA = 6  # Ixx, Iyy, Izz
MASS = 9
ADDED = 10  # |X_u_dot| ... |N_r_dot|, 6
LIN = 16  # X_u ... N_r, 6 (printed signs, ERRATA 3)
QUAD = 22  # X_|u|u ... N_|r|r, 6
WEIGHT = 28
BUOY = 29
RBZ = 30
HEIGHT = 31
FREE_SURFACE = 32  # 1.0: buoyancy falls above z = 0
N_MODEL = 33


def model_vector(model: VehicleModel) -> Arr:
    v = np.zeros(N_MODEL)
    v[MD:MD + 6] = np.diag(model.M)
    v[INERTIA:INERTIA + 3] = model.inertia
    v[MASS] = model.mass
    v[ADDED:ADDED + 6] = model.added_mass
    v[LIN:LIN + 6] = model.lin_damping
    v[QUAD:QUAD + 6] = model.quad_damping
    v[WEIGHT], v[BUOY], v[RBZ] = model.weight, model.buoyancy, model.r_bz
    v[HEIGHT], v[FREE_SURFACE] = model.height, float(model.free_surface)
    return v


Trig = tuple[float, float, float, float, float, float]
V6 = tuple[float, float, float, float, float, float]  # a small vector as values: no array


@njit_inline
def row6(a: Arr, row: int) -> V6:
    """a[row] of an (n, 6) array as a tuple (no array view)."""
    return (a[row, 0], a[row, 1], a[row, 2], a[row, 3], a[row, 4], a[row, 5])


@njit_inline
def take6(a: Arr, offset: int) -> V6:
    """a[offset:offset + 6] as a tuple (no array view: none to count references to)."""
    return (a[offset], a[offset + 1], a[offset + 2], a[offset + 3], a[offset + 4],
            a[offset + 5])


@njit_inline
def trig(eta: Arr) -> Trig:
    """(cos phi, sin phi, cos theta, sin theta, cos psi, sin psi) of eta: computed once per
    state and passed to the functions below (libm calls are most of their cost)."""
    return (math.cos(eta[3]), math.sin(eta[3]), math.cos(eta[4]), math.sin(eta[4]),
            math.cos(eta[5]), math.sin(eta[5]))


@njit_inline
def rotation(cf: float, sf: float, ct: float, st: float, cp: float, sp: float
             ) -> tuple[float, float, float, float, float, float, float, float, float]:
    """R(Theta) body -> NED row-major, eq. (4) (zyx, Fossen 2011 eq. (2.18))."""
    return (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
            sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
            -st, ct * sf, ct * cf)


def R_matrix(eta: Arr) -> Arr:
    """R(Theta) of eta as a (3, 3) array, for numpy callers (links, vehicle, SITL sensors):
    ``rotation`` of ``trig(eta)``."""
    return np.array(rotation(*trig(eta))).reshape(3, 3)


@njit_inline
def euler_rates(tr: Trig, p: float, q: float, r: float) -> tuple[float, float, float]:
    """T(Theta) w, eq. (5): the Euler angle rates of the body rates w = (p, q, r) (or of any
    body-frame angular vector); singular at theta = +-pi/2. ``tr`` = trig(eta)."""
    cf, sf, ct, st = tr[0], tr[1], tr[2], tr[3]
    tt = st / ct
    return p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct


@njit_inline
def eta_dot(tr: Trig, nu: Arr) -> tuple[float, float, float, float, float, float]:
    """Kinematics, eq. (1): eta_dot = J(eta) nu, J = blockdiag(R, T) of eqs. (3)-(5)."""
    cf, sf, ct, st, cp, sp = tr
    R = rotation(cf, sf, ct, st, cp, sp)
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    a = euler_rates(tr, p, q, r)
    return (R[0] * u + R[1] * v + R[2] * w, R[3] * u + R[4] * v + R[5] * w,
            R[6] * u + R[7] * v + R[8] * w, a[0], a[1], a[2])


@njit_inline
def submerged_fraction(z: float, height: float) -> float:
    """Free surface: fully submerged for z >= 0 (the paper's assumption); above, a box hull's
    submerged share 1 + z / height, 0 at z = -height. A positively buoyant vehicle floats where
    f B = W: z = -height (1 - W / B) (-14 mm for the VTec U-IV)."""
    if z >= 0.0:
        return 1.0
    return max(0.0, 1.0 + z / height)


@njit_inline
def restoring(W: float, buoyancy: float, r_bz: float, cf: float, sf: float, ct: float,
              st: float, submerged: float) -> tuple[float, float, float, float, float, float]:
    """g(eta), eq. (9) with the yaw row 0 (ERRATA 4); ``submerged`` scales the buoyancy."""
    B = buoyancy * submerged
    wb = W - B
    return (wb * st, -wb * ct * sf, -wb * ct * cf, -r_bz * B * ct * sf, -r_bz * B * st, 0.0)


@njit_inline
def nu_dot(m: Arr, tr: Trig, z: float, nu: Arr, tau: V6 | Arr, vc_ned: Arr, out: Arr) -> None:
    """Body acceleration into ``out``: eq. (19) with ERRATA 7, M nu_dot + C_RB(nu) nu +
    C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau, nu_r = nu - [R^T v_c,NED; 0], and the free
    surface on the buoyancy; ``tr`` = trig(eta), z = eta[2]."""
    cf, sf, ct, st, cp, sp = tr
    R = rotation(cf, sf, ct, st, cp, sp)
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    ur = u - (R[0] * vc_ned[0] + R[3] * vc_ned[1] + R[6] * vc_ned[2])
    vr = v - (R[1] * vc_ned[0] + R[4] * vc_ned[1] + R[7] * vc_ned[2])
    wr = w - (R[2] * vc_ned[0] + R[5] * vc_ned[1] + R[8] * vc_ned[2])
    # C_RB(nu) nu = [w x (m v); w x (I w)]   (v x m v = 0), Fossen 2011 eq. (3.57)
    mass = m[MASS]
    a0, a1, a2 = mass * u, mass * v, mass * w
    b0, b1, b2 = m[INERTIA] * p, m[INERTIA + 1] * q, m[INERTIA + 2] * r
    h0 = q * a2 - r * a1
    h1 = r * a0 - p * a2
    h2 = p * a1 - q * a0
    h3 = q * b2 - r * b1
    h4 = r * b0 - p * b2
    h5 = p * b1 - q * b0
    # C_A(nu_r) nu_r = [w x a_A; v_r x a_A + w x b_A], Fossen 2011 eq. (6.43)
    a0, a1, a2 = m[ADDED] * ur, m[ADDED + 1] * vr, m[ADDED + 2] * wr
    b0, b1, b2 = m[ADDED + 3] * p, m[ADDED + 4] * q, m[ADDED + 5] * r
    h0 += q * a2 - r * a1
    h1 += r * a0 - p * a2
    h2 += p * a1 - q * a0
    h3 += vr * a2 - wr * a1 + q * b2 - r * b1
    h4 += wr * a0 - ur * a2 + r * b0 - p * b2
    h5 += ur * a1 - vr * a0 + p * b1 - q * b0
    # D(nu_r) nu_r, eq. (8)
    h0 -= (m[LIN] + m[QUAD] * abs(ur)) * ur
    h1 -= (m[LIN + 1] + m[QUAD + 1] * abs(vr)) * vr
    h2 -= (m[LIN + 2] + m[QUAD + 2] * abs(wr)) * wr
    h3 -= (m[LIN + 3] + m[QUAD + 3] * abs(p)) * p
    h4 -= (m[LIN + 4] + m[QUAD + 4] * abs(q)) * q
    h5 -= (m[LIN + 5] + m[QUAD + 5] * abs(r)) * r
    sub = submerged_fraction(z, m[HEIGHT]) if m[FREE_SURFACE] != 0.0 else 1.0
    g = restoring(m[WEIGHT], m[BUOY], m[RBZ], cf, sf, ct, st, sub)
    h0 += g[0]
    h1 += g[1]
    h2 += g[2]
    h3 += g[3]
    h4 += g[4]
    out[0] = (tau[0] - h0) / m[MD]
    out[1] = (tau[1] - h1) / m[MD + 1]
    out[2] = (tau[2] - h2) / m[MD + 2]
    out[3] = (tau[3] - h3) / m[MD + 3]
    out[4] = (tau[4] - h4) / m[MD + 4]
    out[5] = (tau[5] - h5) / m[MD + 5]


@njit_inline
def nominal_forces(m: Arr, tr: Trig, nu: Arr
                   ) -> tuple[float, float, float, float, float, float]:
    """n(eta, nu) = C(nu) nu + D(nu) nu + g(eta) of the nominal model the controller knows
    (eq. (7) with ERRATA 2, (8), (9); no current, fully submerged): M nu_dot = tau - n."""
    cf, sf, ct, st, cp, sp = tr
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    a0, a1, a2 = m[MD] * u, m[MD + 1] * v, m[MD + 2] * w
    b0, b1, b2 = m[MD + 3] * p, m[MD + 4] * q, m[MD + 5] * r
    g = restoring(m[WEIGHT], m[BUOY], m[RBZ], cf, sf, ct, st, 1.0)
    return ((q * a2 - r * a1) - (m[LIN] + m[QUAD] * abs(u)) * u + g[0],
            (r * a0 - p * a2) - (m[LIN + 1] + m[QUAD + 1] * abs(v)) * v + g[1],
            (p * a1 - q * a0) - (m[LIN + 2] + m[QUAD + 2] * abs(w)) * w + g[2],
            (v * a2 - w * a1 + q * b2 - r * b1) - (m[LIN + 3] + m[QUAD + 3] * abs(p)) * p
            + g[3],
            (w * a0 - u * a2 + r * b0 - p * b2) - (m[LIN + 4] + m[QUAD + 4] * abs(q)) * q
            + g[4],
            (u * a1 - v * a0 + p * b1 - q * b0) - (m[LIN + 5] + m[QUAD + 5] * abs(r)) * r
            + g[5])


@njit_inline
def J_dot_nu_parts(tr: Trig, nu: Arr) -> tuple[float, float, float, float, float, float]:
    """J_dot(eta) nu = [R (w x v); T_dot w] along eta_dot = J nu, as (w x v, T_dot w):
    R_dot = R S(w) (Fossen 2011 eq. (2.56)), T_dot = dT/dphi phi_dot + dT/dtheta theta_dot."""
    cf, sf, ct, st, cp, sp = tr
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    tt = st / ct
    phd, thd, _ = euler_rates(tr, p, q, r)  # phi_dot, theta_dot of eq. (1)
    cc = ct * ct
    return (q * w - r * v, r * u - p * w, p * v - q * u,
            (cf * tt * q - sf * tt * r) * phd + (sf / cc * q + cf / cc * r) * thd,
            (-sf * q - cf * r) * phd,
            (cf / ct * q - sf / ct * r) * phd + (sf * st / cc * q + cf * st / cc * r) * thd)


@njit_inline
def J_inv_mul(tr: Trig, x: V6 | Arr) -> V6:
    """J(eta)^-1 x, J^-1 = blockdiag(R^T, T^-1) in closed form (Fossen 2011 eq. (2.31))."""
    cf, sf, ct, st, cp, sp = tr
    R = rotation(cf, sf, ct, st, cp, sp)
    return (R[0] * x[0] + R[3] * x[1] + R[6] * x[2],
            R[1] * x[0] + R[4] * x[1] + R[7] * x[2],
            R[2] * x[0] + R[5] * x[1] + R[8] * x[2],
            x[3] - st * x[5],
            cf * x[4] + ct * sf * x[5],
            -sf * x[4] + ct * cf * x[5])


@njit_inline
def inertial_f(m: Arr, tr: Trig, nu: Arr) -> tuple[float, float, float, float, float, float]:
    """f of eta_ddot = f + G tau (ERRATA 6): f = J M^-1 (-n(eta, nu)) + J_dot nu, with
    J_dot nu = [R (w x v); T_dot w], T_dot = dT/dphi phi_dot + dT/dtheta theta_dot."""
    cf, sf, ct, st, cp, sp = tr
    R = rotation(cf, sf, ct, st, cp, sp)
    n = nominal_forces(m, tr, nu)
    acc0, acc1, acc2 = -n[0] / m[MD], -n[1] / m[MD + 1], -n[2] / m[MD + 2]
    acc3, acc4, acc5 = -n[3] / m[MD + 3], -n[4] / m[MD + 4], -n[5] / m[MD + 5]
    wx0, wx1, wx2, jd3, jd4, jd5 = J_dot_nu_parts(tr, nu)
    a = euler_rates(tr, acc3, acc4, acc5)  # T of the angular acceleration
    return (R[0] * acc0 + R[1] * acc1 + R[2] * acc2 + R[0] * wx0 + R[1] * wx1 + R[2] * wx2,
            R[3] * acc0 + R[4] * acc1 + R[5] * acc2 + R[3] * wx0 + R[4] * wx1 + R[5] * wx2,
            R[6] * acc0 + R[7] * acc1 + R[8] * acc2 + R[6] * wx0 + R[7] * wx1 + R[8] * wx2,
            a[0] + jd3, a[1] + jd4, a[2] + jd5)


@njit_inline
def force_for_acceleration(m: Arr, tr: Trig, wv: V6) -> V6:
    """tau = G^-1 wv = M J^-1 wv (ERRATA 6)."""
    x = J_inv_mul(tr, wv)
    return (m[MD] * x[0], m[MD + 1] * x[1], m[MD + 2] * x[2], m[MD + 3] * x[3],
            m[MD + 4] * x[4], m[MD + 5] * x[5])


@njit_inline
def disturbance(m: Arr, tr: Trig, vc_ned: Arr, out: Arr) -> None:
    """gamma = C_A(nu_c) nu_c + D(nu_c) nu_c of eq. (20) for the irrotational body-frame
    current nu_c = [R^T v_c,NED; 0]: [D_lin(v_c) v_c; v_c x (A_lin v_c)]. Reporting only
    (ERRATA 7), never inside the plant."""
    cf, sf, ct, st, cp, sp = tr
    R = rotation(cf, sf, ct, st, cp, sp)
    v0 = R[0] * vc_ned[0] + R[3] * vc_ned[1] + R[6] * vc_ned[2]
    v1 = R[1] * vc_ned[0] + R[4] * vc_ned[1] + R[7] * vc_ned[2]
    v2 = R[2] * vc_ned[0] + R[5] * vc_ned[1] + R[8] * vc_ned[2]
    out[0] = -(m[LIN] + m[QUAD] * abs(v0)) * v0
    out[1] = -(m[LIN + 1] + m[QUAD + 1] * abs(v1)) * v1
    out[2] = -(m[LIN + 2] + m[QUAD + 2] * abs(v2)) * v2
    a0, a1, a2 = m[ADDED] * v0, m[ADDED + 1] * v1, m[ADDED + 2] * v2
    out[3], out[4], out[5] = v1 * a2 - v2 * a1, v2 * a0 - v0 * a2, v0 * a1 - v1 * a0


EULER = 0
RK4 = 1


@njit_inline
def plant_step(m: Arr, integrator: int, tr: Trig, eta: Arr, nu: Arr, tau: V6 | Arr,
               vc_ned: Arr, dt: float, eta_next: Arr, nu_next: Arr) -> None:
    """One step of the plant with tau and v_c held over [t, t + dt) into eta_next, nu_next:
    forward Euler exactly as ERRATA 13 (eta and nu both advanced from step k values), or
    classical RK4. ``tr`` = trig(eta)."""
    if integrator == EULER:
        ed = eta_dot(tr, nu)
        nu_dot(m, tr, eta[2], nu, tau, vc_ned, nu_next)
        for i in range(6):
            eta_next[i] = eta[i] + dt * ed[i]
            nu_next[i] = nu[i] + dt * nu_next[i]
        return
    _rk4(m, tr, eta, nu, (tau[0], tau[1], tau[2], tau[3], tau[4], tau[5]), vc_ned, dt,
         eta_next, nu_next)


@njit
def _rk4(m: Arr, tr: Trig, eta: Arr, nu: Arr, tau: V6, vc_ned: Arr, dt: float,
         eta_next: Arr, nu_next: Arr) -> None:
    """Classical RK4 of ``plant_step``: a function of its own, so that its scratch arrays
    never sit in the compiled loops that inline the Euler step (an array made or released
    between two uses of another array keeps numba from pruning that one's reference counts)."""
    nd = np.empty(6)
    h = 0.5 * dt
    e, n = np.empty(6), np.empty(6)
    ke, kn = np.empty((4, 6)), np.empty((4, 6))
    for stage in range(4):
        if stage == 0:
            e[:], n[:] = eta, nu
        else:
            c = dt if stage == 3 else h
            for i in range(6):
                e[i] = eta[i] + c * ke[stage - 1, i]
                n[i] = nu[i] + c * kn[stage - 1, i]
        te = tr if stage == 0 else trig(e)
        ed = eta_dot(te, n)
        nu_dot(m, te, e[2], n, tau, vc_ned, nd)
        for i in range(6):
            ke[stage, i], kn[stage, i] = ed[i], nd[i]
    c = dt / 6.0
    for i in range(6):
        eta_next[i] = eta[i] + c * (ke[0, i] + 2.0 * ke[1, i] + 2.0 * ke[2, i] + ke[3, i])
        nu_next[i] = nu[i] + c * (kn[0, i] + 2.0 * kn[1, i] + 2.0 * kn[2, i] + kn[3, i])
