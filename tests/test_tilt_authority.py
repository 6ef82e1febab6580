"""The tilt authority (issue 18, autopilot/core/tilt_authority.py): the outer allocation over
the tilt, the tilt filter, the physical limit with tilt, and pinned figures of the compiled
runs (docs/tilt-authority.md)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from autopilot.core import control, jit
from autopilot.core import tilt_authority as ta
from autopilot.core.reference import paper_helix
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl import kernel
from sitl.physical_limit import infeasible_at_every_tilt, infeasible_steps
from sitl.simulation import simulate, simulate_stepwise
from tests.test_numerics import FIELDS, INTERPRETED, ROOT, same_bits
from tools.tilt_study import SATURATION_AWARE, tilt_set

TILT = tilt_set()  # params/tilt-authority.parm


def _setup(over: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                           np.ndarray]:
    p = ParamSet({**TILT, **(over or {})})
    P = config.control_vector(p)
    geom = config.thruster_geometry(p)
    return P, geom.B, geom.B_inv, P[control.TILT:control.TILT + ta.N_PARAMS]


def _demand(F: tuple[float, float, float], M0: tuple[float, float, float] = (0.0, 0.0, 0.0)
            ) -> np.ndarray:
    d = np.zeros(ta.N_TILT)
    d[ta.FX:ta.FZ + 1], d[ta.M0X:ta.M0Z + 1] = F, M0
    return d


def _share(P: np.ndarray, Binv: np.ndarray, q: np.ndarray, d: np.ndarray, phi: float,
           theta: float) -> float:
    """lambda of the cost at (phi, theta): the share of the force that fits."""
    r = np.empty(4)
    ta._residual(P, Binv, d, 1.0, 0.0, phi, theta, 0.0, 0.0, q[ta.MARGIN] * 35.0,
                 math.sqrt(q[ta.REG]), math.sqrt(q[ta.WM]), r)
    return 1.0 - float(r[0])


def test_parameters_off_by_default_and_the_set_enables_them() -> None:
    assert ParamSet()["ATT_TILT_ENABLE"] == 0.0
    assert config.control_vector(ParamSet())[control.TILT + ta.ENABLE] == 0.0
    P, _, _, q = _setup()
    assert q[ta.ENABLE] == 1.0
    assert q[ta.MAX] == pytest.approx(math.radians(30.0))  # degrees in, radians inside


def test_no_tilt_where_level_flight_delivers() -> None:
    # Holding depth against the buoyancy only: the thrusters must push 9.56 N down (W - B =
    # -9.56 N), 4.78 N per vertical thruster, far inside m T_max = 28 N. The force share is
    # 1 level, so only the pull back to the reference is left: the optimum is (0, 0).
    P, B, Binv, q = _setup()
    d = _demand((0.0, 0.0, 9.56))
    assert _share(P, Binv, q, d, 0.0, 0.0) == 1.0
    phi, theta, cost = ta.target_tilt(P, Binv, 35.0, q, d, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert abs(phi) < 1e-6 and abs(theta) < 1e-6 and cost < 1e-12


def test_a_sway_demand_beyond_level_authority_is_met_by_rolling() -> None:
    # 30 N east and the 9.56 N down that the positive buoyancy takes: within the margin of
    # 0.8 (28 N per thruster) level flight delivers 91 % of it (the sway authority is 4 x
    # 28 N x cos 75.92 deg = 27 N). Rolled to port (phi < 0) the body z axis leans east
    # (R e_z = (0, -sin phi, cos phi)), so the vertical thrusters' downward push also pushes
    # east: at -15 deg the whole force fits (grid in the comment of the docs), the roll moment
    # r_bz B sin(phi) = 6.8 N m well inside the roll authority (25 N m). The pull back to
    # level (0.01 per rad^2) and the kinks of lambda (piecewise in the angles: Gauss-Newton
    # stops at a kink) leave the solution a little short of that: above 97 %, and the cost
    # (1 - lambda)^2 + ... ten times below level flight's 0.092^2 = 0.0084.
    P, B, Binv, q = _setup()
    d = _demand((0.0, 30.0, 9.56))
    assert _share(P, Binv, q, d, 0.0, 0.0) == pytest.approx(0.908, abs=1e-3)
    assert _share(P, Binv, q, d, math.radians(-15.0), 0.0) == 1.0
    phi, theta, cost = ta.target_tilt(P, Binv, 35.0, q, d, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert math.radians(-20.0) < phi < math.radians(-5.0)
    assert abs(theta) < math.radians(1.0)  # roll, the cheap axis
    assert _share(P, Binv, q, d, phi, theta) > 0.97
    assert cost < 0.1 * 0.092 ** 2


def test_the_tilt_stays_within_its_bounds_however_large_the_demand() -> None:
    P, B, Binv, q = _setup()
    for F in ((500.0, 0.0, 0.0), (0.0, -800.0, 100.0), (300.0, 300.0, -300.0)):
        phi, theta, _ = ta.target_tilt(P, Binv, 35.0, q, _demand(F), 0.3, 0.0, 0.0, 0.0,
                                       0.0)
        assert abs(phi) <= q[ta.MAX] + 1e-12
        assert abs(theta) <= q[ta.PMAX] + 1e-12


def test_filter_limits_rate_and_acceleration_and_does_not_overshoot() -> None:
    # A step of the target from 0 to 0.5 rad: the offset follows with |rate| <= r_max and
    # |acceleration| <= a_max (rounding aside), brakes in time (sqrt(2 a_max |e|)), and
    # settles: omega 2 rad/s, within 1e-3 rad after 10 s. The braking is a velocity loop of
    # bandwidth 2 omega behind the braking curve, so it passes the target a little: 2.4 % of
    # the step measured (0.7 deg on 29 deg), held below 3 %.
    _, _, _, q = _setup()
    o = np.zeros(ta.N_TILT)
    dt, target = 0.01, 0.5
    rates, accs, pos = [], [], []
    for _ in range(1000):
        ta._follow(o, ta.O_PHI, target, q[ta.OMEGA], q[ta.RATE], q[ta.ACC], dt)
        rates.append(o[ta.O_PHI_DOT])
        accs.append(o[ta.O_PHI_DDOT])
        pos.append(o[ta.O_PHI])
    assert max(abs(r) for r in rates) <= q[ta.RATE] + 1e-12
    assert max(abs(a) for a in accs) <= q[ta.ACC] + 1e-12
    assert max(pos) <= 1.03 * target
    assert abs(pos[-1] - target) < 1e-3


def test_physical_limit_with_tilt() -> None:
    # The tilt grid contains the level pose, so a step holdable level is holdable with tilt:
    # tilted <= level, step by step; with ATT_TILT_MAX 0 the two are the same test.
    p = ParamSet({"CUR_MODEL": 2.0, "SIM_SEED": 6.0})
    r = simulate(p, 60.0)
    model, geom = config.vehicle_model(p), config.thruster_geometry(p)
    sl = slice(3000, 6000, 5)
    refs = [paper_helix(t) for t in r.t[sl]]
    ref = [np.array([getattr(x, a) for x in refs]) for a in ("eta", "eta_dot", "eta_ddot")]
    level = infeasible_steps(model, geom, ref[0], ref[1], ref[2], r.vc_ned[sl])
    tilted = infeasible_at_every_tilt(model, geom, ref[0], ref[1], ref[2], r.vc_ned[sl],
                                      math.radians(30.0))
    flat = infeasible_at_every_tilt(model, geom, ref[0], ref[1], ref[2], r.vc_ned[sl], 0.0)
    assert not (tilted & ~level).any()
    assert (flat == level).all()
    assert tilted.sum() < level.sum()  # seed 6 from 30 to 60 s: tilt rescues steps


def _metrics(over: dict[str, float], seed: int, currents: float = 2.0) -> np.ndarray:
    p = ParamSet({**over, "CUR_MODEL": currents})
    done, m, _ = kernel.run_one(kernel.prepare(p, "antsmc", "paper-helix", 10000), seed)
    assert done == 10000
    return m


def test_currents_off_accuracy_and_reaching_time_unchanged() -> None:
    # Without a current level flight always has margin: no tilt, the saturation-aware
    # figures (1.4 mm, 3.36 s; issue 18: at most 2 mm and 4 s).
    m = _metrics(TILT, 0, currents=0.0)
    assert m[0] <= 2e-3
    assert m[5] <= 4.0


# pinned on seeds 6 and 12 (docs/tilt-authority.md): tilt authority 0.422 / 0.572 m, against
# the printed law's 1.616 / 1.898 m and the saturation-aware set's 0.949 / 1.108 m; the
# clairvoyant optimiser of issue 18 reached 0.21 / 0.19 m there
PINNED = {6: 0.422, 12: 0.572}


@pytest.mark.parametrize("seed", sorted(PINNED))
def test_pinned_seeds(seed: int) -> None:
    m = _metrics(TILT, seed)
    printed = _metrics({}, seed)
    assert m[0] < printed[0]  # no seed worse than the printed law
    assert m[0] == pytest.approx(PINNED[seed], rel=0.01)
    assert m[0] < 0.6 * _metrics(SATURATION_AWARE, seed)[0]  # 2.2x and 1.9x the level set
    assert m[7] <= 1.0  # chattering, N per step
    assert max(m[2], m[3]) <= math.radians(35.0)  # roll and pitch errors after 20 s


def test_compiled_run_equals_the_step_by_step_drivers_with_tilt() -> None:
    # uuv-sim's compiled loop against ControlLoop + PlantRunner (the autopilot's driver),
    # with the tilt authority on a seed where it tilts to 30 deg: the same bits
    p = ParamSet({**TILT, "CUR_MODEL": 2.0, "SIM_SEED": 6.0})
    same_bits(simulate(p, 40.0), simulate_stepwise(p, 40.0)[0])


@pytest.mark.skipif(not jit.COMPILED, reason="numba not installed: nothing compiled to compare")
def test_compiled_and_interpreted_tilt_are_bit_identical() -> None:
    # The law as Python (NUMBA_DISABLE_JIT=1) and as machine code: the same bits over the
    # reaching phase of seed 6, where the thrusters saturate and the tilt engages (up to 15 deg
    # in the first seconds), so the outer allocation, the filter and the envelope all run.
    cases = [("tilt", {**TILT, "CUR_MODEL": 2.0, "SIM_SEED": 6.0}, 4.0)]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run([sys.executable, "-c", INTERPRETED, json.dumps(cases)], env=env,
                          capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    r = simulate(ParamSet(cases[0][1]), cases[0][2])
    assert np.abs(r.eta[:, 3]).max() > math.radians(5.0)  # it did tilt
    for k in FIELDS:
        assert np.array_equal(np.asarray(got["tilt"][k]), getattr(r, k).astype(float),
                              equal_nan=True), k
