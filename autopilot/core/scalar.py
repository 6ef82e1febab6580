"""Scalar fast paths: the model, plant and ANTSMC equations written out with Python floats.

The readable references are ``model.py``, ``plant.py`` and ``antsmc.py`` (numpy matrices, the
paper's notation); this module computes the same quantities without building 6x6 matrices:

* C(nu) nu = [w x a; v x a + w x b] with a = M_lin v, b = M_rot w (the -S(.) blocks of ERRATA 2
  applied to nu), likewise C_RB and C_A (ERRATA 7); D(nu) nu elementwise (eq. (8));
* J^-1 in closed form (R^T, and T^-1 of Fossen 2011 eq. (2.31)) instead of a linear solve, so
  tau = M J^-1 (eta_ddot_d - f + delta - u_a) (ERRATA 6).

Same arithmetic up to the order of operations and the solve: results agree with the references
to rounding (tests: 1e-12 relative per call, 1e-9 along 20 s trajectories).

The functions are generic over an ``ops`` namespace: ``FLOAT`` (math on Python floats, the
default, for one vehicle) or ``ARRAY`` (numpy), where every state component is an array over
many runs at once (``sitl/batch.py``): the same lines of algebra serve both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from autopilot.core.allocation import ThrusterGeometry
from autopilot.core.antsmc import AntsmcGains
from autopilot.core.model import VehicleModel

F6 = list[Any]


class _FloatOps:
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    abs = staticmethod(abs)

    @staticmethod
    def sig(x: float, a: float) -> float:
        return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0

    @staticmethod
    def wrap(a: float) -> float:
        w = math.fmod(a + math.pi, 2.0 * math.pi)
        if w < 0.0:
            w += 2.0 * math.pi
        w -= math.pi
        return w + 2.0 * math.pi if w <= -math.pi else w

    @staticmethod
    def submerged(z: float, height: float) -> float:
        return 1.0 if z >= 0.0 else max(0.0, 1.0 + z / height)


class _ArrayOps:
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    abs = staticmethod(np.abs)

    @staticmethod
    def sig(x: Any, a: float) -> Any:
        return np.sign(x) * np.abs(x) ** a

    @staticmethod
    def wrap(a: Any) -> Any:
        w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
        return np.where(w <= -np.pi, w + 2.0 * np.pi, w)

    @staticmethod
    def submerged(z: Any, height: float) -> Any:
        return np.where(z >= 0.0, 1.0, np.maximum(0.0, 1.0 + z / height))


FLOAT = _FloatOps()
ARRAY = _ArrayOps()
Ops = _FloatOps | _ArrayOps


class ScalarModel:
    """Model constants unpacked to floats once."""

    def __init__(self, model: VehicleModel) -> None:
        self.Md = [float(x) for x in model.M.diagonal()]
        self.m = float(model.mass)
        self.I = [float(x) for x in model.inertia]
        self.A = [float(x) for x in model.added_mass]
        self.L = [float(x) for x in model.lin_damping]
        self.Q = [float(x) for x in model.quad_damping]
        self.W = float(model.weight)
        self.B = float(model.buoyancy)
        self.rbz = float(model.r_bz)
        self.height = float(model.height)
        self.free_surface = bool(model.free_surface)


def _trig(phi: Any, theta: Any, psi: Any, ops: Ops = FLOAT) -> tuple[Any, ...]:
    c, s = ops.cos, ops.sin
    return (c(phi), s(phi), c(theta), s(theta), c(psi), s(psi))


def _R(cf: float, sf: float, ct: float, st: float, cp: float, sp: float) -> tuple[float, ...]:
    """R(Theta) row-major, eq. (4)."""
    return (cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
            sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
            -st, ct * sf, ct * cf)


def _g(sm: ScalarModel, cf: float, sf: float, ct: float, st: float, submerged: float
       ) -> tuple[float, float, float, float, float]:
    B = sm.B * submerged
    wb = sm.W - B
    return (wb * st, -wb * ct * sf, -wb * ct * cf, -sm.rbz * B * ct * sf, -sm.rbz * B * st)


def nu_dot(sm: ScalarModel, eta: Any, nu: Any, tau: Any,
           vc: Any, ops: Ops = FLOAT) -> F6:
    """plant.nu_dot: eq. (19) with the body-frame current and the free surface."""
    cf, sf, ct, st, cp, sp = _trig(eta[3], eta[4], eta[5], ops)
    R = _R(cf, sf, ct, st, cp, sp)
    u, v, w, p, q, r = nu
    # nu_r = nu - [R^T v_c; 0]
    ur = u - (R[0] * vc[0] + R[3] * vc[1] + R[6] * vc[2])
    vr = v - (R[1] * vc[0] + R[4] * vc[1] + R[7] * vc[2])
    wr = w - (R[2] * vc[0] + R[5] * vc[1] + R[8] * vc[2])
    m = sm.m
    I0, I1, I2 = sm.I
    A = sm.A
    # C_RB(nu) nu = [w x (m v); w x (I w)]   (v x m v = 0)
    a0, a1, a2 = m * u, m * v, m * w
    b0, b1, b2 = I0 * p, I1 * q, I2 * r
    h0 = q * a2 - r * a1
    h1 = r * a0 - p * a2
    h2 = p * a1 - q * a0
    h3 = q * b2 - r * b1
    h4 = r * b0 - p * b2
    h5 = p * b1 - q * b0
    # C_A(nu_r) nu_r = [w x a_A; v_r x a_A + w x b_A]
    a0, a1, a2 = A[0] * ur, A[1] * vr, A[2] * wr
    b0, b1, b2 = A[3] * p, A[4] * q, A[5] * r
    h0 += q * a2 - r * a1
    h1 += r * a0 - p * a2
    h2 += p * a1 - q * a0
    h3 += vr * a2 - wr * a1 + q * b2 - r * b1
    h4 += wr * a0 - ur * a2 + r * b0 - p * b2
    h5 += ur * a1 - vr * a0 + p * b1 - q * b0
    # D(nu_r) nu_r
    L, Q = sm.L, sm.Q
    nr = (ur, vr, wr, p, q, r)
    h = [h0, h1, h2, h3, h4, h5]
    for i in range(6):
        x = nr[i]
        h[i] -= (L[i] + Q[i] * ops.abs(x)) * x
    sub = ops.submerged(eta[2], sm.height) if sm.free_surface else 1.0
    g = _g(sm, cf, sf, ct, st, sub)
    for i in range(5):
        h[i] += g[i]
    Md = sm.Md
    return [(tau[i] - h[i]) / Md[i] for i in range(6)]


def eta_dot(eta: Any, nu: Any, ops: Ops = FLOAT) -> F6:
    cf, sf, ct, st, cp, sp = _trig(eta[3], eta[4], eta[5], ops)
    R = _R(cf, sf, ct, st, cp, sp)
    u, v, w, p, q, r = nu
    tt = st / ct
    return [R[0] * u + R[1] * v + R[2] * w, R[3] * u + R[4] * v + R[5] * w,
            R[6] * u + R[7] * v + R[8] * w,
            p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct]


def step_euler(sm: ScalarModel, eta: Any, nu: Any, tau: Any,
               vc: Any, dt: float, ops: Ops = FLOAT) -> tuple[F6, F6]:
    """plant.step_euler (ERRATA 13)."""
    ed = eta_dot(eta, nu, ops)
    nd = nu_dot(sm, eta, nu, tau, vc, ops)
    return [eta[i] + dt * ed[i] for i in range(6)], [nu[i] + dt * nd[i] for i in range(6)]


def antsmc_tau(sm: ScalarModel, gains: AntsmcGains, eta: Any, nu: Any,
               ref_eta: Any, ref_dot: Any, ref_ddot: Any,
               K1: Any, ops: Ops = FLOAT) -> tuple[F6, F6]:
    """antsmc.control_tau: tau of eqs. (26)-(27) with ERRATA 6, and s of eq. (24)."""
    cf, sf, ct, st, cp, sp = _trig(eta[3], eta[4], eta[5], ops)
    R = _R(cf, sf, ct, st, cp, sp)
    u, v, w, p, q, r = nu
    tt = st / ct
    ed = (R[0] * u + R[1] * v + R[2] * w, R[3] * u + R[4] * v + R[5] * w,
          R[6] * u + R[7] * v + R[8] * w,
          p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct)
    al, be, K2 = gains.alpha_f, gains.beta_f, gains.K2_f
    wv = [0.0] * 6
    s = [0.0] * 6
    # f = J M^-1 (-C nu - D nu - g) + J_dot nu, nominal model (no current, no surface)
    Md = sm.Md
    a0, a1, a2 = Md[0] * u, Md[1] * v, Md[2] * w
    b0, b1, b2 = Md[3] * p, Md[4] * q, Md[5] * r
    c = (q * a2 - r * a1, r * a0 - p * a2, p * a1 - q * a0,
         v * a2 - w * a1 + q * b2 - r * b1, w * a0 - u * a2 + r * b0 - p * b2,
         u * a1 - v * a0 + p * b1 - q * b0)
    g = _g(sm, cf, sf, ct, st, 1.0) + (0.0,)
    L, Q = sm.L, sm.Q
    acc = [(-c[i] + (L[i] + Q[i] * ops.abs(nu[i])) * nu[i] - g[i]) / Md[i] for i in range(6)]
    # J_dot nu = [R (w x v); T_dot w], T_dot = dT/dphi phi_dot + dT/dtheta theta_dot
    wx = (q * w - r * v, r * u - p * w, p * v - q * u)
    phd, thd = ed[3], ed[4]
    c2 = ct * ct
    jd3 = (cf * tt * q - sf * tt * r) * phd + (sf / c2 * q + cf / c2 * r) * thd
    jd4 = (-sf * q - cf * r) * phd
    jd5 = (cf / ct * q - sf / ct * r) * phd + (sf * st / c2 * q + cf * st / c2 * r) * thd
    f = (R[0] * acc[0] + R[1] * acc[1] + R[2] * acc[2] + R[0] * wx[0] + R[1] * wx[1]
         + R[2] * wx[2],
         R[3] * acc[0] + R[4] * acc[1] + R[5] * acc[2] + R[3] * wx[0] + R[4] * wx[1]
         + R[5] * wx[2],
         R[6] * acc[0] + R[7] * acc[1] + R[8] * acc[2] + R[6] * wx[0] + R[7] * wx[1]
         + R[8] * wx[2],
         acc[3] + sf * tt * acc[4] + cf * tt * acc[5] + jd3,
         cf * acc[4] - sf * acc[5] + jd4,
         (sf * acc[4] + cf * acc[5]) / ct + jd5)
    sig = ops.sig
    for i in range(6):
        e = ref_eta[i] - eta[i]
        if i >= 3:
            e = ops.wrap(e)
        e_dot = ref_dot[i] - ed[i]
        bi, ai = be[i], al[i]
        si = e + ai * sig(e_dot, bi)
        s[i] = si
        delta = sig(e_dot, 2.0 - bi) / (ai * bi)
        u_a = -K1[i] * sig(si, 0.5) - K2[i] * si
        wv[i] = ref_ddot[i] - f[i] + delta - u_a
    # tau = M J^-1 w with J^-1 = blockdiag(R^T, T^-1)
    x0 = R[0] * wv[0] + R[3] * wv[1] + R[6] * wv[2]
    x1 = R[1] * wv[0] + R[4] * wv[1] + R[7] * wv[2]
    x2 = R[2] * wv[0] + R[5] * wv[1] + R[8] * wv[2]
    x3 = wv[3] - st * wv[5]
    x4 = cf * wv[4] + ct * sf * wv[5]
    x5 = -sf * wv[4] + ct * cf * wv[5]
    return [Md[0] * x0, Md[1] * x1, Md[2] * x2, Md[3] * x3, Md[4] * x4, Md[5] * x5], s


def K1_rate(gains: AntsmcGains, K1: Sequence[float], s: Sequence[float]) -> F6:
    """antsmc.K1_rate, eq. (28) as printed (ERRATA 9); NaN where s is NaN, as np.sign."""
    out = []
    kmin_, mu, ka = gains.K_min_f, gains.mu_f, gains.k_alpha_f
    for i in range(6):
        kmin = kmin_[i]
        if K1[i] > kmin:
            d = abs(s[i]) - mu[i]
            out.append(ka[i] * (1.0 if d > 0 else -1.0 if d < 0 else 0.0 if d == 0 else d))
        else:
            out.append(kmin)
    return out


class ScalarMixer:
    """allocation.mix with floats: T = B^-1 tau, each clipped to +-thrust_max."""

    def __init__(self, geom: ThrusterGeometry) -> None:
        self.Binv = [[float(x) for x in row] for row in geom.B_inv]
        self.B = [[float(x) for x in row] for row in geom.B]
        self.lim = float(geom.thrust_max)

    def mix(self, tau: Sequence[float]) -> tuple[F6, list[bool]]:
        lim = self.lim
        T, sat = [], []
        t0, t1, t2, t3, t4, t5 = tau
        for row in self.Binv:
            x = row[0] * t0 + row[1] * t1 + row[2] * t2 + row[3] * t3 + row[4] * t4 + row[5] * t5
            if x > lim:
                T.append(lim)
                sat.append(True)
            elif x < -lim:
                T.append(-lim)
                sat.append(True)
            else:
                T.append(x)
                sat.append(False)
        return T, sat

    def wrench(self, T: Sequence[float]) -> F6:
        t0, t1, t2, t3, t4, t5 = T
        return [row[0] * t0 + row[1] * t1 + row[2] * t2 + row[3] * t3 + row[4] * t4
                + row[5] * t5 for row in self.B]


def step_rk4(sm: ScalarModel, eta: Sequence[float], nu: Sequence[float], tau: Sequence[float],
             vc: Sequence[float], dt: float) -> tuple[F6, F6]:
    """plant.step_rk4."""
    def f(e: Sequence[float], n: Sequence[float]) -> tuple[F6, F6]:
        return eta_dot(e, n), nu_dot(sm, e, n, tau, vc)

    h = 0.5 * dt
    k1e, k1n = f(eta, nu)
    k2e, k2n = f([eta[i] + h * k1e[i] for i in range(6)], [nu[i] + h * k1n[i] for i in range(6)])
    k3e, k3n = f([eta[i] + h * k2e[i] for i in range(6)], [nu[i] + h * k2n[i] for i in range(6)])
    k4e, k4n = f([eta[i] + dt * k3e[i] for i in range(6)],
                 [nu[i] + dt * k3n[i] for i in range(6)])
    c = dt / 6.0
    return ([eta[i] + c * (k1e[i] + 2.0 * k2e[i] + 2.0 * k3e[i] + k4e[i]) for i in range(6)],
            [nu[i] + c * (k1n[i] + 2.0 * k2n[i] + 2.0 * k3n[i] + k4n[i]) for i in range(6)])


INTEGRATORS = {"euler": step_euler, "rk4": step_rk4}
