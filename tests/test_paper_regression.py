"""Regression on the paper's scenario (section 4.1): paper-helix, 100 s, dt 0.01 s, Euler."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import RunMetrics, compute_metrics
from sitl.simulation import SimResult, simulate


def run(controller: str = "antsmc", **overrides: float) -> tuple[SimResult, RunMetrics]:
    p = ParamSet(overrides)
    r = simulate(p, 100.0, controller)
    m = compute_metrics(config.vehicle_model(p), r.t, r.eta, r.eta_d, r.thrust, r.saturated,
                        r.s, r.vc_ned)
    return r, m


@pytest.fixture(scope="module")
def currents_off() -> tuple[SimResult, RunMetrics]:
    return run(CUR_MODEL=0)


def test_currents_off_tracks_the_helix(currents_off: tuple[SimResult, RunMetrics]) -> None:
    r, m = currents_off
    assert r.t.size == 10000 and r.t[-1] == pytest.approx(99.99)
    assert m.rmse_pos <= 0.005  # issue: <= 5 mm after 20 s (measured 1.39 mm)
    assert np.all(np.abs(r.thrust) <= 35.0)
    assert m.reach_time <= 15.0  # every |s_i| < 0.05 by t = 15 s ...
    assert np.abs(r.s[r.t >= 15.0]).max() < 0.05  # ... and staying there
    # the initial pose error (0.5, 2, 0.5) m is beyond thrust authority: saturation only early
    assert r.saturated[r.t >= 15.0].sum() == 0


def test_currents_off_adaptive_gains_follow_eq_28(
        currents_off: tuple[SimResult, RunMetrics]) -> None:
    # In closed loop every step of K1 is one of the three slopes of (28): +k_alpha, -k_alpha
    # (above K_min) or +K_min (at or below it). Since it only falls while above K_min, it never
    # drops below K_min - dt k_alpha. From K1_x(0) = 1.4 (ERRATA 10) the x gain can only fall at
    # 0.1 /s, so K1_x(t) >= 1.4 - 0.1 t.
    r, _ = currents_off
    gains = config.antsmc_gains(ParamSet())
    slopes = np.diff(r.K1, axis=0) / 0.01
    allowed = np.stack([gains.k_alpha, -gains.k_alpha, gains.K_min])  # (3, 6)
    assert np.all(np.isclose(slopes[:, None, :], allowed[None], rtol=1e-6, atol=1e-9).any(axis=1))
    assert np.all(r.K1 >= gains.K_min - 0.01 * gains.k_alpha - 1e-12)
    assert np.all(r.K1[:, 0] >= 1.4 - 0.1 * r.t - 1e-9)


def test_paper_currents_seed_1_pinned() -> None:
    # Pinned from this implementation (seed 1, default parameters). Tolerance 1e-3 relative:
    # the run is deterministic, but LAPACK/numpy versions may change the last bits of the 6x6
    # solves and saturation events amplify them over 10,000 steps.
    r, m = run(CUR_MODEL=2, SIM_SEED=1)
    assert np.isfinite(r.eta).all() and np.isfinite(r.K1).all()
    assert m.rmse_pos == pytest.approx(0.27077, rel=1e-3)
    assert m.max_pos_err == pytest.approx(1.03585, rel=1e-3)
    assert m.reach_time == pytest.approx(4.38, abs=0.011)
    assert m.sat_fraction == pytest.approx(0.2404, abs=0.002)
    assert m.chattering == pytest.approx(1.21108, rel=1e-3)
    assert m.mean_sq_thrust == pytest.approx(242.600, rel=1e-3)
    assert m.peak_disturbance[0] == pytest.approx(66.037, rel=1e-3)


def test_pid_baseline_currents_off() -> None:
    # Computed-torque PID on the nominal model: e'' + Kd e' + Kp e + Ki int e = 0 per axis with a
    # triple pole at -1 rad/s (position): the helix is tracked to well under 5 mm after 20 s.
    r, m = run("pid", CUR_MODEL=0)
    assert m.rmse_pos < 0.005
    assert np.isnan(r.K1).all() and np.isnan(m.reach_time)


def test_rk4_plant_gives_the_same_tracking(currents_off: tuple[SimResult, RunMetrics]) -> None:
    # Swapping the plant integrator changes the discretisation error of the plant only; the
    # controller still tracks within the same 5 mm bound and the trajectories agree to mm.
    r_rk4, m_rk4 = run(CUR_MODEL=0, SIM_INTEG=1)
    r_eu, _ = currents_off
    assert m_rk4.rmse_pos <= 0.005
    late = r_eu.t >= 20.0
    assert np.abs(r_rk4.eta[late, :3] - r_eu.eta[late, :3]).max() < 0.005
