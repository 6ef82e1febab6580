"""Adaptive non-singular terminal sliding mode controller, eqs. (24)-(28).

Read with ERRATA 6 (tau = M J^-1 (eta_ddot_d - f + delta - u_a)), 9 (second branch of (28) as
printed), 10 (K1 initial values), 14 (gains) and 15 (wrapped angle errors).

The equations are compiled scalar functions (``autopilot.core.jit``) over float64 arrays: the
gains as one (7, 6) matrix ``gains_matrix(AntsmcGains)`` with the rows below, the model as
``dynamics.model_vector``. ``control_tau`` and ``K1_rate`` are the same functions for numpy
callers (tests, tools). The controller's state (K1 and the rate of (28) found at the last
sample) lives with the control step, ``autopilot.core.control``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core import dynamics as dyn
from autopilot.core.angles import wrap
from autopilot.core.jit import njit_inline
from autopilot.core.model import Vec, VehicleModel
from autopilot.core.reference import Reference

Arr = Vec  # float64 arrays (the compiled functions take float64 only)
V6 = dyn.V6

# rows of the gains matrix
ALPHA, BETA, K2, K_ALPHA, MU, K_MIN, K1_0 = range(7)


@dataclass(frozen=True)
class AntsmcGains:
    """Per-axis gains in the order x, y, z, phi, theta, psi (section 4.1, ERRATA 14)."""

    alpha: Vec  # sliding surface (24), > 0
    beta: Vec  # exponent of (24), 1 < beta < 2
    K2: Vec  # proportional reaching gain (27), > 0
    k_alpha: Vec  # adaptation rate (28), > 0
    mu: Vec  # sliding-loss threshold (28), > 0
    K_min: Vec  # lower gain bound (28), > 0
    K1_0: Vec  # initial adaptive gain (ERRATA 10)
    saturation_aware: bool = False  # adaptation frozen on axes whose tau was not met
    leak: float = 0.0  # 1/s: sigma-modification, K1 pulled back toward K1_0


def gains_matrix(g: AntsmcGains) -> Arr:
    """The gains as the (7, 6) float64 matrix the compiled functions take (rows ALPHA...)."""
    rows = (g.alpha, g.beta, g.K2, g.k_alpha, g.mu, g.K_min, g.K1_0)
    return np.ascontiguousarray([np.broadcast_to(np.asarray(r, dtype=float), 6) for r in rows])


@njit_inline
def sig(x: float, a: float) -> float:
    """sig(x)^a = sign(x) |x|^a."""
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


@njit_inline
def _axis(a: float, b: float, k2: float, e: float, e_dot: float, eta_ddot_d: float, f_i: float,
          K1_i: float, half: float) -> tuple[float, float]:
    """(s_i, w_i) of one axis: s of eq. (24); w = eta_ddot_d - f + delta - u_a of (26)-(27)
    (alpha a, beta b, K2 k2)."""
    s = e + a * sig(e_dot, b)  # eq. (24)
    delta = sig(e_dot, 2.0 - b) / (a * b)  # delta of (26)
    u_a = -K1_i * sig(s, half) - k2 * s  # eq. (27)
    return s, eta_ddot_d - f_i + delta - u_a


@njit_inline
def antsmc_tau(m: Arr, G: Arr, tr: dyn.Trig, eta: Arr, nu: Arr, ref: Arr, K1: V6 | Arr
               ) -> tuple[V6, V6]:
    """(tau, s): tau of eqs. (26)-(27) with ERRATA 6 and s of eq. (24), for a given K1.
    ``ref`` is (3, 6): eta_d, eta_dot_d, eta_ddot_d; ``tr`` = dynamics.trig(eta)."""
    ed = dyn.eta_dot(tr, nu)
    f = dyn.inertial_f(m, tr, nu)
    # 0.5 as a value the compiler cannot see: pow(x, 0.5) stays a libm pow call, as in Python,
    # instead of being rewritten as sqrt (which may differ by one unit in the last place)
    half = 0.5 + 0.0 * G[ALPHA, 0]
    s0, w0 = _axis(G[ALPHA, 0], G[BETA, 0], G[K2, 0],
                   ref[0, 0] - eta[0], ref[1, 0] - ed[0], ref[2, 0], f[0],
                   K1[0], half)
    s1, w1 = _axis(G[ALPHA, 1], G[BETA, 1], G[K2, 1],
                   ref[0, 1] - eta[1], ref[1, 1] - ed[1], ref[2, 1], f[1],
                   K1[1], half)
    s2, w2 = _axis(G[ALPHA, 2], G[BETA, 2], G[K2, 2],
                   ref[0, 2] - eta[2], ref[1, 2] - ed[2], ref[2, 2], f[2],
                   K1[2], half)
    # angle errors wrapped (ERRATA 15)
    s3, w3 = _axis(G[ALPHA, 3], G[BETA, 3], G[K2, 3],
                   wrap(ref[0, 3] - eta[3]), ref[1, 3] - ed[3], ref[2, 3],
                   f[3], K1[3], half)
    s4, w4 = _axis(G[ALPHA, 4], G[BETA, 4], G[K2, 4],
                   wrap(ref[0, 4] - eta[4]), ref[1, 4] - ed[4], ref[2, 4],
                   f[4], K1[4], half)
    s5, w5 = _axis(G[ALPHA, 5], G[BETA, 5], G[K2, 5],
                   wrap(ref[0, 5] - eta[5]), ref[1, 5] - ed[5], ref[2, 5],
                   f[5], K1[5], half)
    return dyn.force_for_acceleration(m, tr, (w0, w1, w2, w3, w4, w5)), (s0, s1, s2, s3, s4, s5)


@njit_inline
def _rate(k_min: float, mu: float, k_alpha: float, K1_i: float, s_i: float) -> float:
    if K1_i > k_min:
        d = abs(s_i) - mu
        return k_alpha * (1.0 if d > 0.0 else -1.0 if d < 0.0 else d)
    return k_min


@njit_inline
def K1_rate(G: Arr, K1: V6 | Arr, s: V6 | Arr) -> V6:
    """Adaptation law (28), the second branch as printed (ERRATA 9): k_alpha sign(|s| - mu)
    above K_min, K_min at or below. NaN where |s| - mu is NaN (as numpy's sign): a NaN sliding
    variable is never taken for "on the surface"."""
    return (_rate(G[K_MIN, 0], G[MU, 0], G[K_ALPHA, 0], K1[0], s[0]),
            _rate(G[K_MIN, 1], G[MU, 1], G[K_ALPHA, 1], K1[1], s[1]),
            _rate(G[K_MIN, 2], G[MU, 2], G[K_ALPHA, 2], K1[2], s[2]),
            _rate(G[K_MIN, 3], G[MU, 3], G[K_ALPHA, 3], K1[3], s[3]),
            _rate(G[K_MIN, 4], G[MU, 4], G[K_ALPHA, 4], K1[4], s[4]),
            _rate(G[K_MIN, 5], G[MU, 5], G[K_ALPHA, 5], K1[5], s[5]))


@njit_inline
def _aware(G: Arr, leak: float, i: int, K1_i: float, s_i: float, unmet_i: float) -> float:
    rate = _rate(G[K_MIN, i], G[MU, i], G[K_ALPHA, i], K1_i, s_i)
    if unmet_i != 0.0 and rate > 0.0:
        rate = 0.0
    return rate - leak * (K1_i - G[K1_0, i])


@njit_inline
def K1_rate_saturation_aware(G: Arr, leak: float, K1: V6 | Arr, s: V6 | Arr, unmet: V6 | Arr
                             ) -> V6:
    """Law (28) made aware of the actuators: on an axis whose tau the thrusters could not
    deliver (``unmet`` != 0), K1 may fall but not rise; and a leak -sigma (K1 - K1_0) pulls it
    back.

    Why: (28) raises K1 whenever |s| > mu. While a thruster is saturated, a larger K1 cannot
    shrink s (the extra force is never produced), so K1 only winds up, and once the current
    eases the wound-up gain drives chattering and overshoot. Freezing the integration while
    the actuator is saturated is conditional integration, the classical anti-windup for any
    integrating law (Astrom and Hagglund, Advanced PID Control, 2006, section 3.5), here for
    the adaptive gain; the leak is Ioannou's sigma-modification (Ioannou and Kokotovic 1984;
    Ioannou and Sun, Robust Adaptive Control, 1996, section 8.5.2), which keeps an adaptive
    gain bounded under disturbances that exceed what the design assumed: with V = s^2 / 2 +
    (K1 - K1*)^2 / (2 k), the leak adds -sigma (K1 - K1*)(K1 - K1_0) <= -sigma/2 (K1 - K1*)^2 +
    sigma/2 (K1* - K1_0)^2 to V', so K1 stays in a ball around K1* instead of drifting. Where
    the thrusters deliver tau and sigma = 0 the law is (28) unchanged.
    """
    return (_aware(G, leak, 0, K1[0], s[0], unmet[0]), _aware(G, leak, 1, K1[1], s[1], unmet[1]),
            _aware(G, leak, 2, K1[2], s[2], unmet[2]), _aware(G, leak, 3, K1[3], s[3], unmet[3]),
            _aware(G, leak, 4, K1[4], s[4], unmet[4]), _aware(G, leak, 5, K1[5], s[5], unmet[5]))


# -- the same functions for numpy callers ---------------------------------------------------

def control_tau(model: VehicleModel, gains: AntsmcGains, eta: Vec, nu: Vec, ref: Reference,
                K1: Vec) -> tuple[Vec, Vec]:
    """(tau, s) of ``antsmc_tau`` for numpy arguments."""
    e = _f(eta)
    tau, s = antsmc_tau(dyn.model_vector(model), gains_matrix(gains), dyn.trig(e), e, _f(nu),
                        np.ascontiguousarray([ref.eta, ref.eta_dot, ref.eta_ddot], dtype=float),
                        _f(K1))
    return np.array(tau), np.array(s)


def K1_rate_of(gains: AntsmcGains, K1: Vec, s: Vec) -> Vec:
    """``K1_rate`` for numpy arguments."""
    return np.array(K1_rate(gains_matrix(gains), _f(K1), _f(s)))


def K1_rate_saturation_aware_of(gains: AntsmcGains, K1: Vec, s: Vec,
                                unmet: NDArray[np.bool_]) -> Vec:
    """``K1_rate_saturation_aware`` for numpy arguments."""
    return np.array(K1_rate_saturation_aware(gains_matrix(gains), float(gains.leak), _f(K1),
                                             _f(s), np.asarray(unmet, dtype=float)))


def _f(x: Vec) -> Arr:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), 6))
