"""Thruster allocation, eq. (10) with ERRATA 12, and the saturating mixer."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from autopilot.core.allocation import ThrusterGeometry, mix, thrust_authority

thrusts = arrays(np.float64, 6, elements=st.floats(-35.0, 35.0))
wrenches = arrays(np.float64, 6, elements=st.floats(-1e4, 1e4))


def test_matrix_matches_errata_vectors(geom: ThrusterGeometry, vectors) -> None:
    np.testing.assert_allclose(geom.B, vectors["allocation_B"], rtol=1e-12, atol=1e-15)


def test_entries_from_table1(geom: ThrusterGeometry) -> None:
    # Row X: |cos 24.81 deg| = 0.907704; row Y: |cos 75.92 deg| = 0.243262; heave from the
    # vertical thrusters is -1 each; lambda_5 = r_hx |c alpha| + r_hy |c delta|
    # = 0.1867 * 0.243262 + 0.2347 * 0.907704 = 0.258453 m.
    B = geom.B
    assert math.isclose(B[0, 0], math.cos(math.radians(24.81)), rel_tol=1e-12)
    assert math.isclose(B[1, 1], math.cos(math.radians(75.92)), rel_tol=1e-12)
    np.testing.assert_array_equal(B[2, 4:], [-1.0, -1.0])
    lam5 = 0.1867 * math.cos(math.radians(75.92)) + 0.2347 * math.cos(math.radians(24.81))
    assert math.isclose(B[5, 1], lam5, rel_tol=1e-12)
    assert abs(np.linalg.det(B)) > 1e-6  # invertible (ERRATA 12)


def test_authority_per_axis(geom: ThrusterGeometry) -> None:
    # ERRATA 12: about X 127 N, Y 34 N, Z 106 N, K 25 N m, M 6.8 N m, N 36 N m.
    np.testing.assert_allclose(thrust_authority(geom), [127, 34, 106, 25, 6.8, 36], rtol=0.02)


@given(thrusts)
def test_feasible_wrench_round_trip(geom: ThrusterGeometry, T: np.ndarray) -> None:
    # tau = B T with |T_i| <= 35 N is feasible, so the mixer reproduces it exactly: no clipping.
    tau = geom.B @ T
    out = mix(geom, tau)
    np.testing.assert_allclose(geom.B @ out.thrust, tau, atol=1e-9)
    np.testing.assert_allclose(out.thrust, T, atol=1e-9)


@given(wrenches)
def test_saturation_bounds(geom: ThrusterGeometry, tau: np.ndarray) -> None:
    out = mix(geom, tau)
    assert np.all(np.abs(out.thrust) <= geom.thrust_max)
    np.testing.assert_array_equal(out.saturated, np.abs(out.thrust_unsat) > geom.thrust_max)
    # unsaturated thrusters are passed through unchanged
    free = ~out.saturated
    np.testing.assert_array_equal(out.thrust[free], out.thrust_unsat[free])
    np.testing.assert_array_equal(np.abs(out.thrust[out.saturated]), geom.thrust_max)


def test_pure_sway_example(geom: ThrusterGeometry) -> None:
    # 20 N of pure sway. Horizontal thrusters T1..T4 = a (-1, 1, -1, 1) cancel in X, Z, M, N and
    # give Y = 4 a |c alpha| = 20 N, so a = 20 / (4 * 0.243262) = 20.5527 N. They leave a roll
    # moment 2a (lambda_1 - lambda_2) = 4 a r_hz |c alpha|, which the vertical pair cancels with
    # T6 = -T5 = -2 a r_hz |c alpha| / r_vy = -0.73406 N.
    ca = math.cos(math.radians(75.92))
    a = 20.0 / (4 * ca)
    t6 = -2 * a * 0.0175 * ca / 0.2384
    out = mix(geom, np.array([0, 20.0, 0, 0, 0, 0]))
    np.testing.assert_allclose(out.thrust, [-a, a, -a, a, -t6, t6], rtol=1e-12)
    assert not out.saturated.any()
