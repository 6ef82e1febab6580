"""Units under the stack: attitude, geodesy, thrust curve, navigation round trip, ESC bank,
DroneCAN reassembly errors, and the batch against single runs (the same current noise, the
same computation split over workers)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.core.attitude import euler_from_quaternion, quaternion_from_euler
from autopilot.core.geodesy import Origin, geodetic_from_ned, ned_from_geodetic
from autopilot.core.model import rotation_matrix
from autopilot.core.thrust_curve import command_from_thrust, thrust_from_command
from autopilot.links.dronecan import messages as M
from autopilot.links.dronecan import transport as T
from autopilot.links.nav_solution import nav_sample
from autopilot.vehicle.nav_input import BadNavigation
from autopilot.vehicle.param_registry import ParamSet
from sitl.batch import current_noise, simulate_batch, simulate_batch_parallel
from sitl.esc_sim import EscBank
from sitl.nav_source import NavSource

angles = st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))


@given(angles)
def test_quaternion_is_the_rotation_of_eq_4(a: tuple[float, float, float]) -> None:
    # The rotation matrix of the quaternion (Fossen 2011 eq. (2.65)) equals R(Theta), and the
    # Euler angles come back (away from the pitch singularity).
    x, y, z, w = quaternion_from_euler(*a)
    Rq = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(Rq, rotation_matrix(*a), atol=1e-12)
    back = euler_from_quaternion(x, y, z, w)
    if abs(a[1]) < 1.45:
        np.testing.assert_allclose(back, a, atol=1e-9)


def test_degenerate_quaternion_is_refused() -> None:
    with pytest.raises(ValueError):
        euler_from_quaternion(0, 0, 0, 0)


@given(st.floats(-1000, 1000), st.floats(-1000, 1000), st.floats(-100, 100))
def test_geodesy_round_trip(x: float, y: float, z: float) -> None:
    o = Origin.from_degrees(25.6514, -100.2895, 12.0)
    back = ned_from_geodetic(o, *geodetic_from_ned(o, x, y, z))
    np.testing.assert_allclose(back, (x, y, z), atol=1e-9)


def test_geodesy_scale() -> None:
    # 1 m north is 1 / R_N rad. At 25.6514 deg: sin^2 = 0.18733, 1 - e^2 sin^2 = 0.998746,
    # R_N = a (1 - e^2) / 0.998746^1.5 = 6,335,439 / 0.998120 = 6,347,37x m (the 1 m step
    # resolves R_N to ~10 m through float rounding of the latitude difference).
    o = Origin.from_degrees(25.6514, -100.2895, 0.0)
    lat, _, _ = geodetic_from_ned(o, 1.0, 0.0, 0.0)
    assert (lat - o.lat) ** -1 == pytest.approx(6.34737e6, abs=50)


@given(st.floats(-35.0, 35.0))
def test_thrust_curve_quantisation(t: float) -> None:
    # one command step is 35 / 8191 N, so the round trip is within half a step
    cmd = command_from_thrust(np.array([t]), 35.0)
    assert -8191 <= cmd[0] <= 8191
    assert abs(thrust_from_command(cmd, 35.0)[0] - t) <= 35.0 / 8191 / 2 + 1e-12


def test_thrust_curve_saturates() -> None:
    assert command_from_thrust(np.array([50.0, -50.0]), 35.0) == (8191, -8191)


@settings(max_examples=50)
@given(st.tuples(*[st.floats(-5, 5)] * 3), angles,
       st.tuples(*[st.floats(-2, 2)] * 6), st.integers(0, 10**9))
def test_navigation_round_trip_is_float32_exact(pos, att, nu, stamp_us) -> None:
    # SITL -> wire -> autopilot: positions via float64 lat/lon (sub-micrometre), height and the
    # quaternion and body velocities as float32 (relative 6e-8), timestamps in microseconds.
    if abs(att[1]) > 1.45:
        return
    params = ParamSet()
    src = NavSource(params)
    eta = np.array([*pos, *att])
    msg = src.solution(stamp_us * 1e-6, eta, np.array(nu))
    wire = M.decode_nav(M.encode_nav(msg))
    s = nav_sample(wire, src.origin)
    assert s.t == pytest.approx(stamp_us * 1e-6, abs=1e-12)
    np.testing.assert_allclose(s.eta[:2], eta[:2], atol=1e-6)
    assert s.eta[2] == pytest.approx(eta[2], abs=1e-6)
    np.testing.assert_allclose(s.eta[3:], eta[3:], atol=2e-6)
    np.testing.assert_allclose(s.nu, nu, rtol=1e-7, atol=1e-7)


def test_non_finite_navigation_is_refused() -> None:
    msg = M.GlobalNavigationSolution(0, math.nan, 0.4, 0.0, 0.0)
    with pytest.raises(BadNavigation):
        nav_sample(msg, Origin(0.4, 0.0, 0.0))


def test_esc_bank_timeout_and_status() -> None:
    # ESC_TIMEOUT 0.25 s: a command heard at t = 1 s holds to t = 1.25 s and stops after.
    escs = EscBank(ParamSet())
    # before any command: stopped, and not a timeout (nothing was running)
    np.testing.assert_array_equal(escs.thrust(0.0), 0.0)
    assert escs.timeouts == 0
    escs.command((8191, -8191, 0, 4096, -2048, 100), 1.0)
    np.testing.assert_allclose(escs.thrust(1.25), thrust_from_command(
        (8191, -8191, 0, 4096, -2048, 100), 35.0))
    np.testing.assert_array_equal(escs.thrust(1.26), 0.0)
    assert escs.timeouts == 6
    escs.command((8191, 0, 0, 0, 0, 0), 2.0)
    st_ = escs.status(2.0)
    # full thrust: rpm_max 3500, current ESC_AMP_MAX 20 A, 100 % power; zero thrust: all zero
    assert (st_[0].rpm, st_[0].current, st_[0].power_rating_pct) == (3500, 20.0, 100)
    assert (st_[1].rpm, st_[1].current) == (0, 0.0)
    # quarter thrust: rpm = 3500 sqrt(0.25) = 1750, current 20 * 0.25^1.5 = 2.5 A
    escs.command((8191 // 4 + 1, 0, 0, 0, 0, 0), 3.0)
    assert escs.status(3.0)[0].rpm == pytest.approx(1750, abs=1)
    assert [s.esc_index for s in st_] == list(range(6))


def frames_of(msg: object, tid: int = 3, source: int = 20) -> tuple[int, list[bytes]]:
    mtype = M.BY_TYPE[type(msg)]
    return T.to_frames(mtype, mtype.encode(msg, True), source, tid, 12)


NAV = M.GlobalNavigationSolution(7, 0.1, 0.2, 1.0, 1.0, 0.0, 0.0, 0.0)  # no NaN: == compares


def test_reassembly_of_a_clean_transfer() -> None:
    r = T.Reassembler(M.BY_DTID)
    can_id, frames = frames_of(NAV)
    out = [r.feed(can_id, f, True, False, 0.0) for f in frames]
    assert out[:-1] == [None] * (len(frames) - 1) and out[-1] is not None
    assert M.decode_nav(out[-1].payload) == NAV and r.stats.error_total == 0


@pytest.mark.parametrize(
    ("mangle", "kind"),
    [
        (lambda fr: fr[1:], "missing_start"),
        (lambda fr: fr[:1] + fr[2:], "toggle"),
        (lambda fr: [fr[0][:-2] + bytes([fr[0][-2] ^ 1]) + fr[0][-1:], *fr[1:]], "crc"),
        (lambda fr: fr[:5] + fr[:], "restarted"),
    ],
)
def test_reassembly_errors_are_counted(mangle, kind: str) -> None:
    r = T.Reassembler(M.BY_DTID)
    can_id, frames = frames_of(NAV)
    results = [r.feed(can_id, f, True, False, 0.0) for f in mangle(frames)]
    assert r.stats.errors.get(kind, 0) >= 1
    if kind == "restarted":  # the restarted copy completes
        assert results[-1] is not None
    else:
        assert all(x is None for x in results)


def test_duplicates_and_unknown_types() -> None:
    r = T.Reassembler(M.BY_DTID)
    can_id, frames = frames_of(NAV)
    # every frame twice (a duplicating bus): still exactly one transfer
    done = [x for f in frames for x in (r.feed(can_id, f, True, False, 0.0),
                                         r.feed(can_id, f, True, False, 0.0)) if x]
    assert len(done) == 1 and r.stats.errors["duplicate_frame"] == len(frames)
    # the same single-frame transfer twice within the window: the second is a duplicate
    sid, sframes = frames_of(M.NodeStatus(5), tid=9)
    assert r.feed(sid, sframes[0], True, False, 1.0) is not None
    assert r.feed(sid, sframes[0], True, False, 1.1) is None
    assert r.stats.errors["duplicate_transfer"] == 1
    assert r.feed(T.message_can_id(16, 4242, 30), b"\x01\xc0", True, False, 0) is None
    assert r.feed(0x12, b"\x01\xc0", False, False, 0) is None
    assert r.stats.errors["unknown_type"] == 1 and r.stats.errors["not_extended"] == 1


def test_stale_partial_transfer_times_out() -> None:
    r = T.Reassembler(M.BY_DTID, transfer_timeout=1.0)
    can_id, frames = frames_of(NAV)
    r.feed(can_id, frames[0], True, False, 0.0)
    assert r.feed(can_id, frames[1], True, False, 2.0) is None
    assert r.stats.errors["timeout"] == 1


def test_batch_draws_the_same_current_noise_as_single_runs() -> None:
    # One generator per seed; n draws at once equal n successive draws (CurrentSource).
    w = current_noise([7, 8], 50, 2.0)
    for row, seed in zip(w, (7, 8), strict=True):
        rng = np.random.default_rng(seed)
        np.testing.assert_array_equal(row, [2.0 * rng.standard_normal() for _ in range(50)])


def test_parallel_batch_is_the_same_computation() -> None:
    # 130 runs split over 2 worker processes give bit-identical per-run results (runs are
    # independent; each worker runs the same code on its share of the seeds).
    p = ParamSet()
    seeds = list(range(100, 230))
    one = simulate_batch(p, seeds, 2.0)
    two = simulate_batch_parallel(p, seeds, 2.0, workers=2)
    np.testing.assert_array_equal(two.seeds, seeds)
    assert np.all(one.rmse_pos > 0)  # a 2 s run: whole-run figures, as sitl.metrics
    for name in ("rmse_pos", "max_pos_err", "chattering", "final_eta", "peak_disturbance"):
        np.testing.assert_array_equal(getattr(two, name), getattr(one, name))
