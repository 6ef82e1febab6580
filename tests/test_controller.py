"""ANTSMC (eqs. (24)-(28), ERRATA 6, 9, 10, 14, 15) and the PID baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from autopilot.core.angles import wrap, wrap_to_pi
from autopilot.core.antsmc import AntsmcGains, control_tau
from autopilot.core.antsmc import K1_rate_of as K1_rate
from autopilot.core.model import J, VehicleModel
from autopilot.core.reference import Reference, paper_helix
from tests import oracle as plant
from tests.oracle import sliding_surface, tracking_errors


def test_tau_matches_errata_vectors(model: VehicleModel, gains: AntsmcGains, geom, vectors) -> None:
    for case in vectors["antsmc"]:
        ref = Reference(*(np.array(case[k]) for k in ("eta_d", "eta_d_dot", "eta_d_ddot")))
        tau, s = control_tau(model, gains, np.array(case["eta"]), np.array(case["nu"]), ref,
                             np.array(case["K1"]))
        np.testing.assert_allclose(s, case["s"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tau, case["tau"], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(geom.B_inv @ tau, case["T"], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("t0", [1.3, 7.0, 42.0])
def test_closed_loop_sliding_dynamics(model: VehicleModel, gains: AntsmcGains, t0: float) -> None:
    # Nominal model, no current, no saturation: with tau of (26) the plant gives
    # eta_ddot = eta_ddot_d + delta - u_a, so e_ddot = u_a - delta and in (25) the delta term
    # cancels e_dot exactly: s_dot = alpha beta |e_dot|^(beta-1) u_a (ERRATA 6). Check it with a
    # central difference of s along the true trajectory (tau held, RK4 over +-h).
    rng = np.random.default_rng(7)
    eta = np.array([0.3, 1.6, 0.4, 0.05, -0.04, 0.08]) + 0.05 * rng.standard_normal(6)
    nu = 0.1 * rng.standard_normal(6)
    K1 = np.array(gains.K1_0)
    ref = paper_helix(t0)
    tau, s0 = control_tau(model, gains, eta, nu, ref, K1)

    h = 1e-4
    zero3 = np.zeros(3)

    def s_at(dt: float) -> np.ndarray:
        e1, n1 = plant.step_rk4(model, eta, nu, tau, zero3, dt)
        e, e_dot = tracking_errors(e1, J(e1) @ n1, paper_helix(t0 + dt))
        return sliding_surface(gains, e, e_dot)

    s_dot_numeric = (s_at(h) - s_at(-h)) / (2 * h)
    e, e_dot = tracking_errors(eta, J(eta) @ nu, ref)
    u_a = -K1 * np.sign(s0) * np.sqrt(np.abs(s0)) - gains.K2 * s0
    s_dot_theory = gains.alpha * gains.beta * np.abs(e_dot) ** (gains.beta - 1) * u_a
    # central-difference error O(h^2 s''') ~ 1e-8 here; |s_dot| is O(0.1 - 10).
    np.testing.assert_allclose(s_dot_numeric, s_dot_theory, rtol=1e-5, atol=1e-6)


def test_adaptation_law_branches(gains: AntsmcGains) -> None:
    # (28): above K_min, K1 rises at k_alpha while |s| > mu and falls at k_alpha while |s| < mu;
    # at or below K_min it rises at rate K_min (ERRATA 9, as printed).
    kmin, ka, mu = gains.K_min, gains.k_alpha, gains.mu
    np.testing.assert_array_equal(K1_rate(gains, kmin + 1.0, mu * 10), ka)
    np.testing.assert_array_equal(K1_rate(gains, kmin + 1.0, mu / 10), -ka)
    np.testing.assert_array_equal(K1_rate(gains, kmin + 1.0, -mu * 10), ka)  # |s| counts
    np.testing.assert_array_equal(K1_rate(gains, kmin, mu * 10), kmin)
    np.testing.assert_array_equal(K1_rate(gains, kmin * 0.5, mu / 10), kmin)


def test_initial_gains_errata_10(gains: AntsmcGains) -> None:
    np.testing.assert_array_equal(gains.K1_0, [1.4, 0.01, 0.01, 6, 1.2, 7])
    np.testing.assert_array_equal(gains.K_min, [0.01, 0.01, 0.01, 6, 1.2, 7])


@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_wrap_to_pi_interval(a: float) -> None:
    w = float(wrap_to_pi(a))
    assert -math.pi < w <= math.pi
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-9


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_wrap_to_pi_is_wrap_elementwise_bit_for_bit(a: float) -> None:
    # the same formula written twice (scalar for the compiled paths, numpy for arrays): the
    # two must give the same bits, at the edges too
    edges = [a, -math.pi, math.pi, 3 * math.pi, -3 * math.pi, 0.0, -0.0, 2 * math.pi]
    got = wrap_to_pi(np.array(edges))
    assert [float(x).hex() for x in got] == [float(wrap(x)).hex() for x in edges]


def test_wrap_edges() -> None:
    assert float(wrap_to_pi(-math.pi)) == math.pi
    assert float(wrap_to_pi(math.pi)) == math.pi
    assert float(wrap_to_pi(3 * math.pi)) == pytest.approx(math.pi)


def test_heading_error_across_pi(model: VehicleModel, gains: AntsmcGains) -> None:
    # psi_d = pi - 0.1 and psi = -pi + 0.1 are 0.2 rad apart across the cut, not 2 pi - 0.2:
    # e_psi = wrap(psi_d - psi) = wrap(2 pi - 0.2) = -0.2 (turn the short way, negative).
    eta = np.array([0, 0, 0, 0, 0, -math.pi + 0.1])
    ref = Reference(np.array([0, 0, 0, 0, 0, math.pi - 0.1]), np.zeros(6), np.zeros(6))
    e, _ = tracking_errors(eta, np.zeros(6), ref)
    assert e[5] == pytest.approx(-0.2, abs=1e-12)
    # With nu = 0, s = e: the surface sees the short-way error too.
    _, s = control_tau(model, gains, eta, np.zeros(6), ref, np.array(gains.K1_0))
    assert s[5] == pytest.approx(-0.2, abs=1e-12)
