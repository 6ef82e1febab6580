"""The compiled kernel equals the Python paths: same trajectories, same metrics."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.vehicle.param_registry import ParamSet
from sitl import kernel
from sitl.batch import simulate_batch
from sitl.simulation import simulate

pytestmark = pytest.mark.skipif(not kernel.AVAILABLE, reason="numba not installed")


@pytest.mark.parametrize(("over", "duration", "scenario"), [
    ({"CUR_MODEL": 0}, 100.0, "paper-helix"),
    ({"CUR_MODEL": 2, "SIM_SEED": 1}, 100.0, "paper-helix"),
    ({"CUR_MODEL": 2, "SIM_SEED": 3}, 100.0, "paper-helix"),  # heavy saturation, K1 wind-up
    ({"CUR_MODEL": 1}, 20.0, "hold"),
])
def test_compiled_run_equals_the_python_fast_path(over: dict[str, float], duration: float,
                                                  scenario: str) -> None:
    # the same floating-point operations in the same order, the same libm calls: the issue's
    # bound is 1e-9 relative; measured here: bit-identical (0.0), also on seed 3 where
    # saturation makes the trajectory sensitive to the last bit
    p = ParamSet(over)
    a = simulate(p, duration, scenario=scenario)
    b = simulate(p, duration, scenario=scenario, compiled=True)
    for name in ("eta", "nu", "eta_d", "thrust", "K1", "s", "vc_ned"):
        x, y = getattr(a, name), getattr(b, name)
        scale = np.maximum(np.abs(x), 1.0)
        assert np.max(np.abs(x - y) / scale) <= 1e-9, name
    assert np.array_equal(a.saturated, b.saturated)


def test_compiled_batch_metrics_equal_single_python_runs() -> None:
    # the batch's metrics, accumulated in the kernel, against sitl.metrics on single runs of
    # the Python fast path: the trajectories are bit-identical, so only the order of the sums
    # differs (rounding, 1e-12 relative)
    from sitl.sim_cli import result_metrics

    p = ParamSet()
    seeds = [1, 2, 3]
    b = simulate_batch(p, seeds, 30.0, compiled=True)
    for i, seed in enumerate(seeds):
        q = ParamSet({"SIM_SEED": seed})
        m = result_metrics(q, simulate(q, 30.0))
        assert b.rmse_pos[i] == pytest.approx(m.rmse_pos, rel=1e-12)
        assert b.max_pos_err[i] == pytest.approx(m.max_pos_err, rel=1e-12)
        np.testing.assert_allclose(b.max_att_err[i], m.max_att_err, rtol=1e-12)
        assert b.reach_time[i] == m.reach_time or (np.isnan(b.reach_time[i])
                                                   and np.isnan(m.reach_time))
        assert b.sat_fraction[i] == m.sat_fraction
        assert b.chattering[i] == pytest.approx(m.chattering, rel=1e-12)
        assert b.mean_sq_thrust[i] == pytest.approx(m.mean_sq_thrust, rel=1e-12)
        np.testing.assert_allclose(b.peak_disturbance[i], m.peak_disturbance, rtol=1e-9)


def test_options_the_kernel_does_not_cover_fall_back_to_python() -> None:
    p = ParamSet({"THR_ALLOC": 1, "CUR_MODEL": 0})
    assert not kernel.supported(p, "antsmc", "paper-helix")
    a = simulate(p, 5.0, compiled=True)  # runs (the Python path), with priority allocation
    b = simulate(p, 5.0)
    assert np.array_equal(a.thrust, b.thrust)
    assert not kernel.supported(ParamSet(), "pid", "paper-helix")
