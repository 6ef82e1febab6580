"""One implementation of each equation (docs/numerics.md): the compiled functions against
ERRATA's vectors and the numpy oracles, every driver of them against the others bit for bit,
and compiled against interpreted (NUMBA_DISABLE_JIT=1) bit for bit."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core import antsmc, jit
from autopilot.core import dynamics as dyn
from autopilot.core.model import VehicleModel
from autopilot.core.reference import paper_helix
from autopilot.links.parm_file import load_parm
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.batch import simulate_batch
from sitl.current_source import CurrentSource
from sitl.metrics import compute_metrics
from sitl.simulation import SimResult, simulate, simulate_stepwise
from tests import oracle
from tests.conftest import DATA

ROOT = DATA.parents[1]
SATURATION_AWARE = {k: v for k, v in load_parm(ROOT / "params" / "saturation-aware.parm",
                                               ParamSet()).items()
                    if k in ("ASMC_ADAPT", "ASMC_LEAK", "ASMC_DOB_W", "THR_ALLOC")}
FIELDS = ("eta", "nu", "eta_d", "thrust", "saturated", "K1", "s", "vc_ned")


def same_bits(a: SimResult, b: SimResult) -> None:
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), name


def test_plant_matches_errata_vectors(model: VehicleModel, geom, vectors) -> None:
    # nu_dot of eq. (19), the function every path runs (ERRATA has no free surface)
    m = dyn.model_vector(dataclasses.replace(model, free_surface=False))
    for case in vectors["plant"]:
        eta = np.array(case["eta"], dtype=float)
        got = np.empty(6)
        dyn.nu_dot(m, dyn.trig(eta), eta[2], np.array(case["nu"], dtype=float),
                   geom.B @ np.array(case["T"]), np.array(case["vc_ned"], dtype=float), got)
        np.testing.assert_allclose(got, case["nu_dot"], rtol=1e-9, atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=12, max_size=12),
       st.lists(st.floats(0, 10), min_size=6, max_size=6), st.floats(0, 100))
def test_compiled_functions_equal_the_numpy_oracles(x, k1, t) -> None:
    # Same equations; closed-form J^-1 instead of a solve, scalar sums instead of matrix
    # products: equal to rounding (1e-12 relative).
    p = ParamSet()
    model, gains, geom = config.vehicle_model(p), config.antsmc_gains(p), \
        config.thruster_geometry(p)
    eta, nu, K1 = np.array(x[:6]), np.array(x[6:]), np.array(k1)
    ref = paper_helix(t)
    tau, s = antsmc.control_tau(model, gains, eta, nu, ref, K1)
    tau2, s2 = oracle.control_tau(model, gains, eta, nu, ref, K1)
    np.testing.assert_allclose(tau, tau2, rtol=0, atol=1e-12 * (1.0 + np.abs(tau2).max()))
    np.testing.assert_allclose(s, s2, rtol=0, atol=1e-12 * (1 + np.abs(s2).max()))
    np.testing.assert_array_equal(antsmc.K1_rate_of(gains, K1, s2),
                                  oracle.K1_rate(gains, K1, s2))
    m, vc, T = dyn.model_vector(model), np.array([0.3, -0.2, 0.1]), geom.B @ (geom.B_inv @ tau)
    nd = np.empty(6)
    dyn.nu_dot(m, dyn.trig(eta), eta[2], nu, T, vc, nd)
    nd2 = oracle.nu_dot(model, eta, nu, T, vc)
    np.testing.assert_allclose(nd, nd2, rtol=0, atol=1e-12 * (1 + np.abs(nd2).max()))
    e1, n1 = np.empty(6), np.empty(6)
    dyn.plant_step(m, dyn.RK4, dyn.trig(eta), eta, nu, tau, vc, 0.01, e1, n1)
    e2, n2 = oracle.step_rk4(model, eta, nu, tau, vc, 0.01)
    np.testing.assert_allclose(e1, e2, atol=1e-12)
    np.testing.assert_allclose(n1, n2, atol=1e-12 * (1 + np.abs(n2).max()))


@pytest.mark.parametrize("currents", [0, 2])
def test_simulation_equals_the_oracle_trajectory(currents: int) -> None:
    # 100 s of the paper scenario against a loop over the oracles (numpy matrices, LU
    # solves): rounding differences only. Pose 1e-9 relative; velocities 1e-8, because
    # rho = sig(s)^(1/2) of (27) has an unbounded slope at s = 0 and magnifies rounding
    # differences of s while the state slides on the surface.
    p = ParamSet({"CUR_MODEL": currents, "SIM_SEED": 1})
    r = simulate(p, 100.0)
    model, gains, geom = config.vehicle_model(p), config.antsmc_gains(p), \
        config.thruster_geometry(p)
    cur = CurrentSource(config.current_params(p), 1, 0.01)
    eta, nu, K1, rate = np.zeros(6), np.zeros(6), np.array(gains.K1_0, dtype=float), None
    etas, nus = np.empty_like(r.eta), np.empty_like(r.nu)
    for k in range(len(r.t)):
        etas[k], nus[k] = eta, nu
        if rate is not None:  # over the interval between samples, as the control step
            K1 = K1 + (k * 0.01 - (k - 1) * 0.01) * rate
        tau, s = oracle.control_tau(model, gains, eta, nu, paper_helix(k * 0.01), K1)
        rate = oracle.K1_rate(gains, K1, s)
        T = np.clip(geom.B_inv @ tau, -geom.thrust_max, geom.thrust_max)
        eta, nu = oracle.step_euler(model, eta, nu, geom.B @ T, cur.velocity_ned(), 0.01)
        cur.advance()
    assert np.abs(etas - r.eta).max() <= 1e-9 * np.abs(r.eta).max()
    assert np.abs(nus - r.nu).max() <= 1e-8 * np.abs(r.nu).max()


CASES = [
    ({"CUR_MODEL": 0}, "antsmc", 100.0, "paper-helix"),
    ({"CUR_MODEL": 2, "SIM_SEED": 3}, "antsmc", 100.0, "paper-helix"),  # heavy saturation
    ({**SATURATION_AWARE, "CUR_MODEL": 2, "SIM_SEED": 5}, "antsmc", 60.0, "paper-helix"),
    ({**SATURATION_AWARE, "GUID_CUR_HDG": 1, "CUR_MODEL": 2, "SIM_SEED": 14}, "antsmc", 60.0,
     "paper-helix"),
    ({"ASMC_ADAPT": 1, "ASMC_LEAK": 0.02, "ASMC_DOB_W": 16.0, "THR_ALLOC": 1, "CUR_MODEL": 2,
      "SIM_SEED": 3}, "antsmc", 40.0, "paper-helix"),
    ({"CUR_MODEL": 2, "SIM_SEED": 2}, "pid", 40.0, "paper-helix"),
    ({"CUR_MODEL": 1, "SIM_INTEG": 1}, "antsmc", 20.0, "hold"),
]


@pytest.mark.parametrize(("over", "controller", "duration", "scenario"), CASES)
def test_compiled_run_equals_the_step_by_step_drivers(over: dict[str, float], controller: str,
                                                      duration: float, scenario: str) -> None:
    # the compiled loop of uuv-sim and the campaigns (sitl.kernel.run) against ControlLoop +
    # PlantRunner one step at a time, as uuv-autopilot and uuv-sitl call the same functions:
    # the same bits, also where saturation makes a trajectory sensitive to the last bit
    p = ParamSet(over)
    same_bits(simulate(p, duration, controller, scenario),
              simulate_stepwise(p, duration, controller, scenario)[0])


def test_batch_rows_are_the_single_runs() -> None:
    # a campaign's row of a seed is the metric vector of that seed's single run, exactly (the
    # same run, the same accumulator over its log)
    for over in ({}, SATURATION_AWARE):
        p = ParamSet(over)
        b = simulate_batch(p, [1, 3], 30.0)
        for i, seed in enumerate((1, 3)):
            q = ParamSet({**over, "SIM_SEED": seed})
            r = simulate(q, 30.0)
            m = compute_metrics(config.vehicle_model(q), r.t, r.eta, r.eta_d, r.thrust,
                                r.saturated, r.s, r.vc_ned)
            assert (b.rmse_pos[i], b.max_pos_err[i], b.chattering[i], b.mean_sq_thrust[i],
                    b.sat_fraction[i]) == (m.rmse_pos, m.max_pos_err, m.chattering,
                                           m.mean_sq_thrust, m.sat_fraction)
            assert tuple(b.max_att_err[i]) == m.max_att_err
            assert tuple(b.peak_disturbance[i]) == m.peak_disturbance
            np.testing.assert_array_equal(b.final_eta[i], simulate_stepwise(q, 30.0)[1].eta)


INTERPRETED = """
import json, sys
import numpy as np
from autopilot.core import jit
from autopilot.vehicle.param_registry import ParamSet
from sitl.simulation import simulate, simulate_stepwise
assert not jit.COMPILED
out = {}
for name, over, duration in json.loads(sys.argv[1]):
    run = simulate_stepwise if name.startswith("stepwise") else simulate
    r = run(ParamSet(over), duration)
    r = r[0] if isinstance(r, tuple) else r
    out[name] = {k: getattr(r, k).astype(float).tolist() for k in FIELDS}
print(json.dumps(out))
""".replace("FIELDS", repr(FIELDS))


@pytest.mark.skipif(not jit.COMPILED, reason="numba not installed: nothing compiled to compare")
def test_compiled_and_interpreted_runs_are_bit_identical() -> None:
    # The same functions run as Python (NUMBA_DISABLE_JIT=1, as without numba) give the same
    # bits as the machine code: IEEE arithmetic in the written order, no fast-math, the same
    # libm. On the paper scenario (currents off, 100 s), on a saturated seed of the printed
    # law (seed 3, K1 winding up), on the recommended saturation-aware controller and through
    # the autopilot's own driver (ControlLoop, as uuv-autopilot runs it).
    cases = [("paper", {"CUR_MODEL": 0}, 100.0),
             ("saturated", {"CUR_MODEL": 2, "SIM_SEED": 3}, 60.0),
             ("aware", {**SATURATION_AWARE, "CUR_MODEL": 2, "SIM_SEED": 5}, 20.0),
             ("stepwise autopilot", {"CUR_MODEL": 2, "SIM_SEED": 1}, 10.0)]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run([sys.executable, "-c", INTERPRETED, json.dumps(cases)], env=env,
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    for name, over, duration in cases:
        run = simulate_stepwise if name.startswith("stepwise") else simulate
        r = run(ParamSet(over), duration)
        r = r[0] if isinstance(r, tuple) else r
        for k in FIELDS:
            x = np.asarray(got[name][k])
            assert np.array_equal(x, getattr(r, k).astype(float), equal_nan=True), (name, k)
