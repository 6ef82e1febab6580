"""Water current model, eqs. (16)-(18) with ERRATA 8."""

from __future__ import annotations

import math

import numpy as np

from autopilot.core.currents import CurrentModel, CurrentParams, current_ned, gauss_markov_step
from sitl.current_source import CurrentSource

PAPER = CurrentParams(CurrentModel.GAUSS_MARKOV, mu=0.05, kappa=0.5, sigma=1.0,
                      alpha_c=0.2617, beta_c=0.6108)


def test_direction_of_eq_18() -> None:
    # |v_c| = V_c and the direction cosines of (18): (c alpha c beta, s beta, s alpha c beta).
    v = current_ned(0.5, 0.2617, 0.6108)
    assert math.isclose(np.linalg.norm(v), 0.5, rel_tol=1e-12)
    np.testing.assert_allclose(v / 0.5, [math.cos(0.2617) * math.cos(0.6108), math.sin(0.6108),
                                         math.sin(0.2617) * math.cos(0.6108)], rtol=1e-12)


def test_source_is_forward_euler_of_eq_16_with_the_seeded_noise() -> None:
    # U_c[k+1] = U_c[k] + dt (-mu U_c[k] + w_k), w_k = sigma * N(0, 1) from default_rng(seed):
    # recover w_k from the speeds and compare with the generator's own draws.
    dt, seed, n = 0.01, 42, 500
    src = CurrentSource(PAPER, seed, dt)
    speeds = []
    for _ in range(n + 1):
        speeds.append(src.speed)
        src.advance()
    U = np.array(speeds) - PAPER.kappa
    assert U[0] == 0.0  # V_c(0) = kappa
    w = (U[1:] - U[:-1] * (1 - PAPER.mu * dt)) / dt
    expected = PAPER.sigma * np.random.default_rng(seed).standard_normal(n)
    np.testing.assert_allclose(w, expected, rtol=1e-9, atol=1e-9)


def test_seed_reproducible_and_distinct() -> None:
    def speeds(seed: int) -> list[float]:
        src = CurrentSource(PAPER, seed, 0.01)
        out = []
        for _ in range(100):
            src.advance()
            out.append(src.speed)
        return out

    assert speeds(3) == speeds(3)
    assert speeds(3) != speeds(4)


def test_stationary_spread_matches_errata_8() -> None:
    # AR(1) with a = 1 - mu dt = 0.9995 and innovation dt * sigma: stationary variance
    # dt^2 sigma^2 / (1 - a^2) = 1e-4 / 0.00099975 = 0.10003 -> std 0.3163 m/s ("near 0.3").
    # 2000 independent chains for 200 s (10 time constants): sample std within 10 %.
    rng = np.random.default_rng(0)
    U = np.zeros(2000)
    for _ in range(20000):
        U = gauss_markov_step(U, rng.standard_normal(2000), 0.05, 0.01)
    expected = math.sqrt(1e-4 / (1 - 0.9995**2))
    assert math.isclose(float(U.std()), expected, rel_tol=0.1)


def test_off_and_constant() -> None:
    off = CurrentSource(CurrentParams(CurrentModel.OFF, 0.05, 0.5, 1.0, 0.2617, 0.6108), 1, 0.01)
    const = CurrentSource(CurrentParams(CurrentModel.CONSTANT, 0.05, 0.5, 1.0, 0.2617, 0.6108), 1,
                          0.01)
    for _ in range(10):
        off.advance()
        const.advance()
    np.testing.assert_array_equal(off.velocity_ned(), 0.0)
    assert math.isclose(np.linalg.norm(const.velocity_ned()), 0.5, rel_tol=1e-12)
