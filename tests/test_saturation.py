"""Beyond the paper: the saturation-aware allocation (invariants, hypothesis), the
saturation-aware adaptation and the disturbance observer (pinned figures), the physical limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core.allocation import PRIORITY, ThrusterGeometry, mix_prioritised
from autopilot.core.antsmc import K1_rate_of as K1_rate
from autopilot.core.antsmc import K1_rate_saturation_aware_of as K1_rate_saturation_aware
from autopilot.core.disturbance_observer import DisturbanceObserver
from autopilot.core.model import VehicleModel
from autopilot.links.parm_file import load_parm
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.batch import simulate_batch
from sitl.metrics import compute_metrics
from sitl.simulation import simulate
from tests.conftest import DATA, run_cli
from tests.oracle import nu_dot
from tools.saturation_study import IMPROVED, OBSERVER_ONLY, run

ROOT = DATA.parents[1]
taus = st.lists(st.floats(-400.0, 400.0, allow_nan=False), min_size=6, max_size=6).map(np.array)


def lp(x: np.ndarray, geom: ThrusterGeometry) -> float:
    return float(np.abs(geom.B_inv @ x).max())


@settings(max_examples=400, deadline=None)
@given(tau=taus, scale=st.floats(0.0, 1.0))
def test_priority_allocation_invariants(geom: ThrusterGeometry, tau: np.ndarray,
                                        scale: float) -> None:
    lim = geom.thrust_max
    out = mix_prioritised(geom, tau * scale)
    met = geom.B @ out.thrust
    # 1. no thruster ever exceeds its limit
    assert np.abs(out.thrust).max() <= lim * (1 + 1e-12)
    # 2. a feasible tau is met exactly
    if lp(tau * scale, geom) <= lim:
        assert np.allclose(met, tau * scale, atol=1e-9 * (1 + np.abs(tau).max()))
    # 3. priority: each group is met exactly whenever it is feasible together with the groups
    #    before it (lower groups zero); so a lower group never costs a higher one authority
    t = tau * scale
    before = np.zeros(6)
    for group in PRIORITY:
        idx = list(group)
        cand = before.copy()
        cand[idx] = t[idx]
        if lp(cand, geom) <= lim * (1 - 1e-9):
            assert np.allclose(met[idx], t[idx], atol=1e-7 * (1 + np.abs(t).max())), group
            before = cand
        else:
            break


def test_priority_allocation_keeps_attitude_where_clipping_rolls(geom: ThrusterGeometry) -> None:
    # a sway demand of 3x the sway authority with a small pitch moment: clipping each thruster
    # produces roll/pitch moments nobody asked for; the priority allocation delivers the pitch
    # moment and zero roll exactly, and as much sway as is left
    tau = np.array([0.0, 100.0, 0.0, 0.0, 1.0, 0.0])
    clipped = np.clip(geom.B_inv @ tau, -geom.thrust_max, geom.thrust_max)
    prio = mix_prioritised(geom, tau)
    assert abs((geom.B @ clipped)[4] - 1.0) > 0.5  # clipping: pitch wrong by > 0.5 N m
    met = geom.B @ prio.thrust
    assert met[3] == pytest.approx(0.0, abs=1e-9) and met[4] == pytest.approx(1.0, abs=1e-9)
    assert 20.0 < met[1] < 34.0  # most of the ~34 N sway authority


def test_saturation_aware_law_freezes_growth_and_leaks(gains) -> None:
    g = dataclasses.replace(gains, saturation_aware=True, leak=0.1)
    K1 = np.array(g.K1_0) + 1.0
    s = np.full(6, 1.0)  # far from the surface: (28) says grow on every axis
    unmet = np.array([True, True, False, False, False, False])
    printed = K1_rate(g, K1, s)
    aware = K1_rate_saturation_aware(g, K1, s, unmet)
    # unmet axes: no growth, only the leak -0.1 (K1 - K1_0) = -0.1; met axes: (28) + leak
    assert np.allclose(aware[:2], -0.1)
    assert np.allclose(aware[2:], printed[2:] - 0.1)


def test_observer_estimates_a_constant_current_force(model: VehicleModel) -> None:
    # the plant with a constant 0.3 m/s current, held at rest by exactly the force that cancels
    # the current's drag: the observer must converge to that force (time constant 1/lam)
    vc = np.array([0.3, 0.0, 0.0])
    eta, nu = np.zeros(6), np.zeros(6)
    obs = DisturbanceObserver(model, bandwidth=2.0)
    gamma = None
    for _ in range(1000):  # 10 s at dt 0.01, five time constants at 2 rad/s
        d_hat = obs.estimate(nu, 0.01)
        # thrust that keeps nu_dot = 0 against the current: tau = n(nu_r) - (n_nominal - d)
        tau = -np.asarray(model.M @ nu_dot(model, eta, nu, np.zeros(6), vc))
        obs.applied(eta, nu, tau)
        gamma = tau
    assert gamma is not None
    # at rest the nominal model predicts only the restoring force g, so the disturbance is
    # d = g - tau: the current's push (about -10.2 N in surge at 0.3 m/s), nothing in heave
    expected = model.g(eta) - gamma
    assert abs(expected[0]) > 5.0 and abs(expected[2]) < 1e-9
    assert np.allclose(d_hat, expected, rtol=1e-3, atol=1e-3)


def test_shipped_parameter_file_is_the_studied_configuration() -> None:
    p = load_parm(ROOT / "params" / "saturation-aware.parm", ParamSet())
    assert {k: p[k] for k in IMPROVED} == IMPROVED


def test_currents_off_the_improved_controller_keeps_the_printed_accuracy() -> None:
    # requirement: position RMSE <= 2 mm after 20 s with the currents off and the printed
    # reaching time (printed: 1.39 mm, reaching 3.51 s); measured 1.39 mm and reaching 3.36 s
    # with the least-squares allocation (the free heading stays at 0: no current, no force),
    # 4.31 s with clipping (the observer sees the free surface at the start as a
    # disturbance), 3.32 s with the priority allocation
    for over, reach in ((IMPROVED, 3.36), ({**IMPROVED, "GUID_CUR_HDG": 1.0}, 3.36),
                        (OBSERVER_ONLY, 4.31), ({**OBSERVER_ONLY, "THR_ALLOC": 1.0}, 3.32)):
        p = ParamSet({**over, "CUR_MODEL": 0})
        r = simulate(p, 100.0)
        late = r.t >= 20.0
        err = np.linalg.norm(r.eta[late, :3] - r.eta_d[late, :3], axis=1)
        assert np.sqrt(np.mean(err**2)) <= 0.002
        inside = np.flatnonzero(np.all(np.abs(r.s) < 0.05, axis=1))
        assert r.t[inside[0]] == pytest.approx(reach, abs=0.05)
        assert np.all(r.eta_d[:, 5] == 0.0)


PRINTED = "ANTSMC as printed"
HELD = "saturation-aware ANTSMC (adaptation + observer + least-squares allocation)"
FREE = "  same, heading free: surge along the current's force"


@pytest.mark.parametrize(("seed", "printed", "held", "free", "impossible"), [
    (5, 3.812, 2.4853, 1.571, 0.68),
    (14, 2.188, 1.2084, 1.038, 0.55),
    (16, 0.0141, 0.0017834, 0.0020136, 0.0),
])
def test_pinned_seeds(seed: int, printed: float, held: float, free: float,
                      impossible: float) -> None:
    """Figures of tools.saturation_study (the table in docs/saturation-study.md), pinned to
    1 %: the printed law, the saturation-aware controller with the paper's heading and with
    the heading free, and the share of steps no thrusts could have held."""
    a, b, c = run(PRINTED, 2, seed), run(HELD, 2, seed), run(FREE, 2, seed)
    assert a.rmse == pytest.approx(printed, rel=0.01)
    assert b.rmse == pytest.approx(held, rel=0.01)
    assert c.rmse == pytest.approx(free, rel=0.01)
    assert a.infeasible == pytest.approx(impossible, abs=0.01)
    # free heading: impossible whichever way the vehicle faced, never more than at psi = 0
    assert c.infeasible <= a.infeasible


def test_runs_apply_the_saturation_aware_options(tmp_path) -> None:
    """``uuv-sim --runs`` with the saturation-aware options: the batch runs them in the
    compiled kernel over the worker processes. Each row of the runs CSV is exactly the single
    run of that seed (the same compiled step, repr-exact in the CSV), and the options are not
    silently dropped: the printed law's batch gives other figures."""
    import csv

    parm = ROOT / "params" / "saturation-aware.parm"
    out = tmp_path / "runs.csv"
    r = run_cli("uuv-sim", "--runs", "2", "--seed", "5", "--duration", "25", "--quiet",
                "--params", str(parm), "--runs-csv", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(row["seed"]) for row in rows] == [5, 6]
    printed = simulate_batch(ParamSet(), [5, 6], 25.0)
    for i, row in enumerate(rows):
        p = load_parm(parm, ParamSet({"SIM_SEED": 5 + i}))
        sim = simulate(p, 25.0)
        m = compute_metrics(config.vehicle_model(p), sim.t, sim.eta, sim.eta_d, sim.thrust,
                            sim.saturated, sim.s, sim.vc_ned)
        assert float(row["rmse_pos"]) == m.rmse_pos
        assert float(row["chattering"]) == m.chattering
        assert float(row["reach_time"]) == m.reach_time
        assert row["controller"] == "antsmc"
        # seeds 5 and 6 saturate: the printed law's figures differ by far more than rounding
        assert abs(printed.chattering[i] - m.chattering) > 0.1 * printed.chattering[i]
