"""Adaptive non-singular terminal sliding mode controller, eqs. (24)-(28).

Read with ERRATA 6 (tau = M J^-1 (eta_ddot_d - f + delta - u_a)), 9 (second branch of (28) as
printed), 10 (K1 initial values), 14 (gains) and 15 (wrapped angle errors). The class keeps
the adaptive gain K1 as its only state; time, states, reference and gains are pushed in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from autopilot.core.angles import wrap_to_pi
from autopilot.core.model import J, Vec, VehicleModel
from autopilot.core.reference import Reference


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
    # the same gains as tuples of Python floats, for the scalar fast path (autopilot.core.scalar)
    alpha_f: tuple[float, ...] = field(init=False, repr=False, compare=False)
    beta_f: tuple[float, ...] = field(init=False, repr=False, compare=False)
    K2_f: tuple[float, ...] = field(init=False, repr=False, compare=False)
    k_alpha_f: tuple[float, ...] = field(init=False, repr=False, compare=False)
    mu_f: tuple[float, ...] = field(init=False, repr=False, compare=False)
    K_min_f: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "K2", "k_alpha", "mu", "K_min"):
            values = tuple(float(x) for x in np.broadcast_to(getattr(self, name), 6))
            object.__setattr__(self, f"{name}_f", values)


def sig(x: Vec, a: Vec | float) -> Vec:
    """sig(x)^a = sign(x) |x|^a."""
    return np.sign(x) * np.abs(x) ** a


def tracking_errors(eta: Vec, eta_dot: Vec, ref: Reference) -> tuple[Vec, Vec]:
    """e = eta_d - eta (angles wrapped, ERRATA 15) and e_dot = eta_dot_d - eta_dot."""
    e = ref.eta - eta
    e[3:] = wrap_to_pi(e[3:])
    return e, ref.eta_dot - eta_dot


def sliding_surface(gains: AntsmcGains, e: Vec, e_dot: Vec) -> Vec:
    """s = e + alpha sig(e_dot)^beta, eq. (24)."""
    return e + gains.alpha * sig(e_dot, gains.beta)


def control_tau(
    model: VehicleModel, gains: AntsmcGains, eta: Vec, nu: Vec, ref: Reference, K1: Vec
) -> tuple[Vec, Vec]:
    """tau of eqs. (26)-(27) with ERRATA 6, and s of eq. (24), for a given K1."""
    eta_dot = J(eta) @ nu
    e, e_dot = tracking_errors(eta, eta_dot, ref)
    s = sliding_surface(gains, e, e_dot)
    delta = sig(e_dot, 2.0 - gains.beta) / (gains.alpha * gains.beta)  # delta of (26)
    rho = sig(s, 0.5)
    u_a = -K1 * rho - gains.K2 * s  # eq. (27)
    f, G = model.inertial_dynamics(eta, nu)
    # eq. (26) with g(chi)^-1 = G^-1 = M J^-1 (ERRATA 6); solve instead of forming the inverse.
    tau = np.linalg.solve(G, ref.eta_ddot - f + delta - u_a)
    return tau, s


def K1_rate(gains: AntsmcGains, K1: Vec, s: Vec) -> Vec:
    """Adaptation law (28), the second branch as printed (ERRATA 9)."""
    above = K1 > gains.K_min
    return np.where(above, gains.k_alpha * np.sign(np.abs(s) - gains.mu), gains.K_min)


def K1_rate_saturation_aware(gains: AntsmcGains, K1: Vec, s: Vec, unmet: NDArray[np.bool_]
                             ) -> Vec:
    """Law (28) made aware of the actuators: on an axis whose tau the thrusters could not
    deliver (``unmet``), K1 may fall but not rise; and a leak -sigma (K1 - K1_0) pulls it back.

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
    rate = K1_rate(gains, K1, s)
    rate = np.where(unmet & (rate > 0.0), 0.0, rate)
    return rate - gains.leak * (K1 - gains.K1_0)


class Antsmc:
    """ANTSMC with its adaptive gain as state. ``update`` returns tau for one step of dt."""

    name = "antsmc"

    def __init__(self, model: VehicleModel, gains: AntsmcGains, fast: bool = True) -> None:
        """``fast`` selects the scalar path of ``autopilot.core.scalar`` (same equations)."""
        self.model = model
        self.gains = gains
        self._scalar = None
        if fast:
            from autopilot.core import scalar

            self._scalar = scalar.ScalarModel(model)
        self.K1: Vec = np.array(gains.K1_0, dtype=float)  # adaptive gain of eq. (28)
        self.K1_k: Vec = self.K1.copy()  # K1 used by the last update (logged at t_k)
        self.s: Vec = np.zeros(6)  # s of the last update
        self._rate: Vec | None = None  # K1_dot found at the last update

    def set_model(self, model: VehicleModel, gains: AntsmcGains) -> None:
        """New model and gains (parameters changed); K1 keeps its value."""
        self.model = model
        self.gains = gains
        if self._scalar is not None:
            from autopilot.core import scalar

            self._scalar = scalar.ScalarModel(model)

    def update(self, eta: Vec, nu: Vec, ref: Reference, dt: float, saturated: bool = False) -> Vec:
        """tau for this sample; ``dt`` is the time since the previous update.

        K1 is advanced by forward Euler over the elapsed interval with the rate of (28) found at
        the previous sample, K1[k] = K1[k-1] + dt K1_dot[k-1], then used for tau[k]. Advancing
        on arrival of the next sample lets an event-driven autopilot use the true interval.
        """
        if self._rate is not None:
            self.K1 = self.K1 + dt * self._rate
        if self._scalar is not None:
            from autopilot.core import scalar

            K1 = self.K1.tolist()
            t, sl = scalar.antsmc_tau(self._scalar, self.gains, eta.tolist(), nu.tolist(),
                                      ref.eta.tolist(), ref.eta_dot.tolist(),
                                      ref.eta_ddot.tolist(), K1)
            tau, s = np.array(t), np.array(sl)
            rate = np.array(scalar.K1_rate(self.gains, K1, sl))
        else:
            tau, s = control_tau(self.model, self.gains, eta, nu, ref, self.K1)
            rate = K1_rate(self.gains, self.K1, s)
        self.s = s
        self.K1_k = self.K1
        self._rate = rate
        return tau

    def actuated(self, unmet: NDArray[np.bool_]) -> None:
        """What the allocation could not deliver of the last tau, per axis: with the
        saturation-aware law, K1 does not rise on those axes over the coming interval."""
        if self.gains.saturation_aware and self._rate is not None:
            self._rate = K1_rate_saturation_aware(self.gains, self.K1, self.s, unmet)
