"""Baseline: computed-torque PID on the same nominal model and mixer.

tau = G^-1 (eta_ddot_d - f + Kp e + Kd e_dot + Ki integral(e)), with f, G of ERRATA 6. With the
nominal model the closed loop of each axis is e_ddot + Kd e_dot + Kp e + Ki int(e) = 0. The
error of a step whose command the mixer clipped is not integrated (conditional-integration
anti-windup, as PX4's rate controllers do with the allocator's saturation flags). A compiled
function (``autopilot.core.jit``); the integral lives with the control step
(``autopilot.core.control``).
"""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.core import dynamics as dyn
from autopilot.core.angles import wrap
from autopilot.core.jit import njit
from autopilot.core.model import Vec

Arr = Vec  # float64 arrays (the compiled functions take float64 only)
V6 = dyn.V6


@dataclass(frozen=True)
class PidGains:
    Kp: Vec  # 1/s^2
    Ki: Vec  # 1/s^3
    Kd: Vec  # 1/s


@njit
def _axis(Kp: float, Ki: float, Kd: float, e: float, e_dot: float, eta_ddot_d: float,
          f_i: float, integral_i: float) -> float:
    """eta_ddot_d + Kp e + Kd e_dot + Ki int(e) - f of one axis."""
    return (eta_ddot_d + Kp * e + Kd * e_dot + Ki * integral_i) - f_i


@njit
def pid_tau(m: Arr, Kp: V6, Ki: V6, Kd: V6, tr: dyn.Trig, eta: Arr, nu: Arr, ref: Arr,
            integral: V6) -> tuple[V6, V6]:
    """(tau, e): tau of the computed-torque PID for the given integral of e, and the tracking
    error e (angles wrapped, ERRATA 15). ``ref`` is (3, 6); ``tr`` = dynamics.trig(eta)."""
    ed = dyn.eta_dot(tr, nu)
    f = dyn.inertial_f(m, tr, nu)
    e0, e1, e2 = ref[0, 0] - eta[0], ref[0, 1] - eta[1], ref[0, 2] - eta[2]
    e3, e4, e5 = wrap(ref[0, 3] - eta[3]), wrap(ref[0, 4] - eta[4]), wrap(ref[0, 5] - eta[5])
    w = (_axis(Kp[0], Ki[0], Kd[0], e0, ref[1, 0] - ed[0], ref[2, 0], f[0], integral[0]),
         _axis(Kp[1], Ki[1], Kd[1], e1, ref[1, 1] - ed[1], ref[2, 1], f[1], integral[1]),
         _axis(Kp[2], Ki[2], Kd[2], e2, ref[1, 2] - ed[2], ref[2, 2], f[2], integral[2]),
         _axis(Kp[3], Ki[3], Kd[3], e3, ref[1, 3] - ed[3], ref[2, 3], f[3], integral[3]),
         _axis(Kp[4], Ki[4], Kd[4], e4, ref[1, 4] - ed[4], ref[2, 4], f[4], integral[4]),
         _axis(Kp[5], Ki[5], Kd[5], e5, ref[1, 5] - ed[5], ref[2, 5], f[5], integral[5]))
    return dyn.force_for_acceleration(m, tr, w), (e0, e1, e2, e3, e4, e5)
