"""The navigation source (issue 16): ``NAV_SOURCE`` is switched on a disarmed vehicle only (while
armed a PARAM_SET of it is refused with the reason and answered with the value in force), and
the helix flown on the onboard estimator in lockstep SITL and in process (``uuv-sim --set
NAV_SOURCE=1``, the same simulated sensors, link decoders and estimator, no I/O)."""

from __future__ import annotations

import re
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.core.estimator import Kind
from autopilot.links.csv_log import read_csv
from autopilot.vehicle.param_registry import ParamSet
from sitl.simulation import SimResult, simulate_on_sensors
from tests.conftest import run_cli
from tests.mavclient import free_udp_port, mavutil
from tests.test_mavlink_guided import guided_armed

ml = mavutil.mavlink


def set_param(gcs, name: str, value: float):  # type: ignore[no-untyped-def]
    gcs.mav.param_set_send(1, 1, name.encode(), value, ml.MAV_PARAM_TYPE_REAL32)
    return gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == name)


def test_nav_source_is_refused_while_armed(stack) -> None:
    s, gcs = stack(speedup=4.0)
    guided_armed(gcs)
    assert set_param(gcs, "NAV_SOURCE", 1).param_value == 0.0  # the value in force
    gcs.wait_text("PARAM_SET NAV_SOURCE can be changed only while disarmed")
    assert gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == 0
    assert set_param(gcs, "NAV_SOURCE", 2).param_value == 2.0


def test_helix_flown_on_the_vehicles_own_sensors(tmp_path: Path, figure) -> None:
    """Lockstep SITL, currents off, the paper's helix for 100 s on IMU + magnetometer + depth
    + DVL (NAV_SOURCE 1), no position fixes, every sensor at its default, documented noise
    (docs/sensors.md). The plant is integrated with RK4 here: the paper's forward Euler moves
    the attitude by a few mrad per second of manoeuvre that no rotation of the true body
    rates gives, which an IMU-driven filter reads as a tilt error (measured: 6 mrad after 1.5
    s of the helix's start). The vehicle arms once the estimator's attitude, heading and
    depth have converged (the test aid waits for it, as arming does). Issue 16's figures,
    measured on the true pose (the SITL's log) and the estimate (the autopilot's):

    * true position RMSE after 20 s <= 0.25 m (measured 0.007 m at the defaults of session
      12, as at session 10's; 0.038 m at EKF_ACC_NSE 0.03) and depth RMSE <= 3 cm (1.3 mm);
    * horizontal drift of the estimate <= 1 % of the distance travelled (measured 0.02 %);
    * the estimate tracks its own reference within 2 cm RMSE (measured 1.6 mm, worst axis);
    * chattering (max |T_i[k+1] - T_i[k]| after 20 s) <= 2 N per step: the controller flies on
      the output predictor (docs/estimator.md), so the DVL's and the magnetometer's updates
      reach it as ramps over 0.5 s and the gyro noise through a 10 Hz low-pass; on the
      filter's own state it was 9.1 N (each DVL update a velocity step); measured 0.71 N
      (0.62 N at session 10's process noise, 1.5 and 2 times the datasheet's).
    """
    # its own DVL port, as the other DVL tests have: the default one may still be held by
    # another stack. A clean-clone run failed here once with exit code 2, which is what the
    # SITL gives when it cannot serve its DVL port (the cause is not proven)
    proc = run_cli("uuv-stack", "--speedup", "0", "--duration", "100", "--currents", "off",
                   "--set", "NAV_SOURCE=1", "--set", "SIM_INTEG=1",
                   "--set", f"DVL_PORT={free_tcp_port()}", "--arm-on-start",
                   "--trajectory", "paper-helix", "--log-dir", str(tmp_path),
                   "--state-dir", str(tmp_path / "state"), "--mavlink",
                   f"udpout:127.0.0.1:{free_udp_port()}", timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert "onboard estimator aligned" in out and "lockstep misses 0" in out
    assert "(0, 0, 0) velocity marked valid" in out  # the A50's fault: said, counted, not fused
    ap, si = read_csv(tmp_path / "autopilot.csv"), read_csv(tmp_path / "sitl.csv")
    idx = np.searchsorted(si["t"], ap["t"])
    assert np.allclose(si["t"][idx], ap["t"])  # one autopilot row per SITL step it answered
    flying = np.isfinite(ap["x_d"])
    t0 = ap["t"][flying][0]
    after = flying & (ap["t"] > t0 + 20.0)
    true = {a: si[a][idx] for a in ("x", "y", "z")}
    err = np.sqrt(sum((true[a] - ap[f"{a}_d"]) ** 2 for a in "xyz"))[after]
    rmse = float(np.sqrt(np.mean(err ** 2)))
    depth = float(np.sqrt(np.mean((true["z"] - ap["z_d"])[after] ** 2)))
    own = max(float(np.sqrt(np.mean((ap[a] - ap[f"{a}_d"])[after] ** 2))) for a in "xyz")
    dist = float(np.sum(np.hypot(np.diff(true["x"][flying]), np.diff(true["y"][flying]))))
    drift = float(np.hypot(ap["x"][-1] - true["x"][-1], ap["y"][-1] - true["y"][-1]))
    T = np.stack([ap[f"T{i}"] for i in range(1, 7)], axis=1)
    chatter = float(np.abs(np.diff(T, axis=0))[after[1:]].max())
    assert rmse <= 0.25, rmse
    assert depth <= 0.03, depth
    assert drift <= 0.01 * dist, (drift, dist)
    assert own <= 0.02, own
    assert chatter <= 2.0, chatter
    figure(f"helix on sensors (NAV_SOURCE 1, lockstep, 100 s): true position RMSE after 20 s "
           f"{rmse:.3f} m, depth {depth * 100:.2f} cm, drift {drift:.3f} m over {dist:.1f} m "
           f"({100 * drift / dist:.2f} %), estimate to its reference {own * 1000:.1f} mm; "
           f"chattering {chatter:.2f} N/step (issue 16: at most 2)")


def helix_figures(r: SimResult) -> dict[str, float]:
    """Issue 16's figures of an in-process run on sensors (as the lockstep test computes them
    from the two CSV logs): true position and depth RMSE after 20 s of flight, drift of the
    estimate over the distance, the estimate's RMSE to its own reference (worst axis), and
    chattering, the largest |T_i[k+1] - T_i[k]| after 20 s."""
    assert r.eta_hat is not None
    flying = np.isfinite(r.eta_d[:, 0])
    after = flying & (r.t > r.t_start + 20.0)
    err = np.linalg.norm(r.eta[:, :3] - r.eta_d[:, :3], axis=1)[after]
    dist = float(np.sum(np.hypot(np.diff(r.eta[flying, 0]), np.diff(r.eta[flying, 1]))))
    return {
        "rmse": float(np.sqrt(np.mean(err ** 2))),
        "depth": float(np.sqrt(np.mean((r.eta[after, 2] - r.eta_d[after, 2]) ** 2))),
        "drift": float(np.hypot(*(r.eta_hat[-1, :2] - r.eta[-1, :2]))) / dist,
        "own": max(float(np.sqrt(np.mean((r.eta_hat[after, i] - r.eta_d[after, i]) ** 2)))
                   for i in range(3)),
        "chatter": float(np.abs(np.diff(r.thrust, axis=0))[after[1:]].max()),
        "dist": dist,
    }


def sensor_params(seed: int) -> ParamSet:
    p = ParamSet()
    for name, value in (("NAV_SOURCE", 1), ("SIM_INTEG", 1), ("CUR_MODEL", 0),
                        ("SIM_SEED", seed)):
        p.set(name, value)
    return p


def test_helix_on_sensors_in_process(figure) -> None:
    """The lockstep test's flight in process (sitl/onboard_nav.py), seeds 1 and 2, each seed a
    new draw of every sensor's noise and turn-on biases. Same bounds (issue 16): true
    position RMSE after 20 s <= 0.25 m (measured 0.007 and 0.011 m), depth RMSE <= 3 cm
    (1.3, 1.8 mm), drift <= 1 % (0.02, 0.02 %), the estimate to its reference <= 2 cm (1.6,
    1.6 mm), chattering <= 2 N per step (0.71 and 0.63 N; 0.62 N both at session 10's process
    noise; 8.9 and 9.7 N on the filter's own state, at EKF_ACC_NSE 0.03). The true error is
    almost all estimation error."""
    for seed in (1, 2):
        r, nav = simulate_on_sensors(sensor_params(seed), 100.0)
        f = helix_figures(r)
        assert 1.0 <= r.t_start <= 3.0  # 1 s static alignment, then convergence
        assert f["rmse"] <= 0.25, f
        assert f["depth"] <= 0.03, f
        assert f["drift"] <= 0.01, f
        assert f["own"] <= 0.02, f
        assert f["chatter"] <= 2.0, f
        assert f["dist"] == pytest.approx(49.7, rel=0.02)
        assert nav.navigator.rejections.total("dvl") > 0  # the A50's (0, 0, 0) fault, counted
        figure(f"helix on sensors in process, seed {seed}: true RMSE {f['rmse']:.3f} m, depth "
               f"{f['depth'] * 100:.2f} cm, drift {100 * f['drift']:.2f} %, own "
               f"{f['own'] * 1000:.1f} mm, chattering {f['chatter']:.2f} N/step")


def test_motion_capture_in_process_under_the_paper_currents(figure) -> None:
    """NAV_SOURCE 2 in process, the paper's currents, seeds 1 and 3, 30 s. The current moves
    the vehicle while it aligns (1 s at rest, thrust zero), so the first motion-capture pose
    is 0.1-0.3 m from the aligned start, tens of its 1 mm sigmas: before the position reset
    that pose and every later one were gated, 437 of 1499 on seed 1, and the filter's
    horizontal error was 1.8 m RMSE. Now the first refused pose resets the position (said
    once), at most 1 % of the poses are refused after it (measured 1 and 6 of 1449), and the
    filter's horizontal error after the start is within the issue's 1 cm (measured 2.6 and
    2.5 mm RMSE)."""
    for seed in (1, 3):
        p = ParamSet()
        p.set("NAV_SOURCE", 2)
        p.set("SIM_SEED", seed)
        r, nav = simulate_on_sensors(p, 30.0)
        assert r.eta_filter is not None
        k = slice(int(round(r.t_start / r.dt)), None)
        e = (r.eta_filter - r.eta)[k]
        horiz = float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))
        resets = [m for m in nav.navigator.events if "position reset to the ODOMETRY" in m]
        fused = nav.navigator.est.counters.fused[Kind.ODOMETRY]
        gated = nav.navigator.rejections.total("odometry")  # gated, and one too old
        assert len(resets) == 1, nav.navigator.events
        assert gated <= 0.01 * fused, nav.summary()
        assert horiz <= 0.01, horiz
        figure(f"motion capture in process, paper currents, seed {seed}: filter horizontal "
               f"error {horiz * 1000:.1f} mm RMSE, {gated} poses refused")


def test_uuv_sim_on_sensors_and_its_bad_values() -> None:
    """``uuv-sim --set NAV_SOURCE=1`` flies on the in-process sensors and estimator and prints
    the estimation figures with its metrics, ``NAV_SOURCE=2`` the same on motion capture
    (8 s at 50 Hz: 399 ODOMETRY messages, the last still within its 10 ms latency; the 50 of
    the first second come while the filter aligns, the 349 after it are fused: at least 340
    asserted); what it cannot do is one line and exit
    code 2: too short a flight to align, and an out-of-range NAV_SOURCE (the parameter
    schema's 0-2). On the paper's Euler plant it notes once on stderr that sensors should fly
    on RK4 (docs/sim.md: under the paper's currents the roll and yaw loops limit-cycled)."""
    ok = run_cli("uuv-sim", "--set", "NAV_SOURCE=1", "--duration", "8", "--currents", "off",
                 "--integrator", "rk4", timeout=300)
    assert ok.returncode == 0, ok.stderr[-2000:]
    assert "navigation on sensors (NAV_SOURCE 1)" in ok.stdout
    assert "horizontal estimation error RMSE" in ok.stdout and "chattering index" in ok.stdout
    assert "estimator fused: depth" in ok.stdout
    assert "note:" not in ok.stderr
    mocap = run_cli("uuv-sim", "--set", "NAV_SOURCE=2", "--duration", "8", "--currents", "off",
                    timeout=300)
    assert mocap.returncode == 0, mocap.stderr[-2000:]
    assert "note: NAV_SOURCE 2 on the Euler plant" in mocap.stderr  # the paper's integrator
    assert "navigation on sensors (NAV_SOURCE 2)" in mocap.stdout
    assert "ODOMETRY 399" in mocap.stdout  # 50 Hz for 8 s, the last one still in its latency
    fused = re.search(r"odometry (\d+)", mocap.stdout)
    assert fused is not None and int(fused.group(1)) >= 340, mocap.stdout
    for bad, why in ((("--set", "NAV_SOURCE=1", "--duration", "1.5"), "must exceed 2 s"),
                     (("--set", "NAV_SOURCE=3"), "NAV_SOURCE")):
        proc = run_cli("uuv-sim", *bad, "--quiet")
        assert proc.returncode == 2, (bad, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("uuv-sim: error:") and why in lines[0]


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_ekf_status_report_follows_the_dvl(stack) -> None:
    """EKF_STATUS_REPORT (as QGroundControl and MAVProxy show it) from the onboard estimator:
    at the surface the DVL has no bottom lock (shallower than DVL_SURF_DEPTH 0.3 m), so the
    filter has attitude and depth but no velocity aiding (CONST_POS_MODE), and GUIDED is
    refused for want of it while ALT_HOLD arms; dived to 1 m on the heave stick, the DVL's
    reports are fused, the velocity and relative-position flags come on, and GUIDED is
    accepted."""
    s, gcs = stack(sitl=False)
    assert s.ap is not None
    port = str(free_tcp_port())
    nav = ("--set", "NAV_SOURCE=1", "--set", f"DVL_PORT={port}", "--dvl-epoch", "0")
    s.ap.stop()
    s.start_autopilot(*nav)
    s.start_sitl(2.0, *nav)
    s.ap.wait_for("onboard estimator aligned")
    f = ml
    at_surface = gcs.recv("EKF_STATUS_REPORT", 10.0, cond=lambda m: m.flags & f.EKF_ATTITUDE)
    assert at_surface.flags & f.EKF_POS_VERT_ABS and at_surface.flags & f.EKF_CONST_POS_MODE
    assert not at_surface.flags & (f.EKF_VELOCITY_HORIZ | f.EKF_UNINITIALIZED)
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 4, 0).result != 0  # GUIDED: no DVL yet
    gcs.wait_text("Mode: GUIDED needs velocity aiding (no DVL velocity)")
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 2, 0).result == 0  # ALT_HOLD
    end = time.monotonic() + 20.0
    while gcs.command(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1).result != 0:  # as a GCS retries
        assert time.monotonic() < end, gcs.texts
        time.sleep(0.2)
    end = time.monotonic() + 10.0  # 20 s simulated of full down stick: PILOT_SPEED_UP 0.5 m/s
    while gcs.recv("LOCAL_POSITION_NED").z < 1.0:
        assert time.monotonic() < end
        gcs.mav.manual_control_send(1, 0, 0, 0, 0, 0)
    dived = gcs.recv("EKF_STATUS_REPORT", 10.0,
                     cond=lambda m: m.flags & f.EKF_VELOCITY_HORIZ)
    assert dived.flags & f.EKF_POS_HORIZ_REL and not dived.flags & f.EKF_CONST_POS_MODE
    assert not dived.flags & f.EKF_POS_HORIZ_ABS  # no position fixes
    assert 0.0 <= dived.velocity_variance < 1.0 and 0.0 <= dived.pos_vert_variance < 1.0
    assert gcs.command(ml.MAV_CMD_DO_SET_MODE, 1, 4, 0).result == 0  # GUIDED, now aided


def test_dvl_start_drifting_in_the_paper_currents(figure) -> None:
    """NAV_SOURCE 1 in process under the paper's currents (the uuv-sim default), seed 1, 40 s,
    RK4. The current turns and carries the vehicle while it aligns (a moving start: the
    alignment says the gyro bias was not calibrated) and at the surface, where the DVL has
    no lock until 0.3 m deep. The alignment gives such a start a velocity prior of a
    current's speed (0.3 m/s per axis) instead of rest's 0.05 m/s, and the first DVL report
    sets the velocity and, through their correlation, the position, holding attitude and
    biases (a Schmidt update, said once), with the attitude's coupling linearised at the
    measured velocity. Measured on the filter's horizontal error after the start + 10 s,
    against the vehicle's true track less its position at the alignment (the filter's
    origin: the 1 s of alignment drifted it 0.14 m), and its own horizontal sd (RMS of each):

    * the defaults (EKF_ACC_NSE 6.865e-4 / EKF_GYR_NSE 4.887e-5, the datasheet's, since
      session 12, docs/estimator.md): 0.140 m against 0.108 m, no DVL report gated (0.124 m
      against 0.123 m at session 10's 0.001 / 1e-4); before the fixes of session 10, the
      filter diverged (91 m against its 1.4 m, 264 of 289 reports gated);
    * the defaults until session 10, 0.03 / 0.001: 0.111 m against 0.162 m (0.098 m against
      0.163 m before session 12's magnetometer Jacobian; before session 10: 0.052 m against
      0.041 m);

    asserted: the error within 2 sd, at most 5 reports gated."""
    for extra in ((), (("EKF_ACC_NSE", 0.03), ("EKF_GYR_NSE", 0.001))):
        p = sensor_params(1)
        p.set("CUR_MODEL", 2)
        for name, value in extra:
            p.set(name, value)
        r, nav = simulate_on_sensors(p, 40.0)
        assert r.eta_filter is not None and r.sd is not None
        events = nav.navigator.events
        assert any("moving: gyro bias not calibrated" in m for m in events), events
        assert sum("velocity set from the DVL's first report" in m for m in events) == 1
        after = r.t > r.t_start + 10.0
        k0 = int(np.argmax(np.isfinite(r.eta_filter[:, 0])))  # the alignment: its origin
        e = (r.eta_filter[:, :2] - (r.eta[:, :2] - r.eta[k0, :2]))[after]
        err = float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))
        sd = float(np.sqrt(np.mean(r.sd[after, 0] ** 2 + r.sd[after, 1] ** 2)))
        gated = nav.navigator.rejections.counts.get(("dvl", "gated"), 0)
        assert err <= 2.0 * sd, (err, sd)
        assert gated <= 5, nav.summary()
        figure(f"DVL start drifting in the paper's currents, {dict(extra) or 'defaults'}: "
               f"filter horizontal error {err:.3f} m against its sd {sd:.3f} m, {gated} DVL "
               "reports gated")
