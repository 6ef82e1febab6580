"""Position fixes flown end to end (issue 16): the SITL's USBL fixes (GPS_INPUT) and motion
capture (ODOMETRY) reach the autopilot over MAVLink, as a companion computer's drivers send
them (uuv-stack gives the SITL the autopilot's port for them), and the onboard estimator fuses
them. Lockstep, currents off, the paper's helix."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from autopilot.links.csv_log import read_csv
from sitl.estimation_metrics import estimation_metrics
from tests.conftest import run_cli
from tests.mavclient import free_udp_port


def fly(tmp: Path, duration: float, *sets: str) -> tuple[dict, dict, str]:  # type: ignore[type-arg]
    args = [a for s in sets for a in ("--set", s)]
    proc = run_cli("uuv-stack", "--speedup", "0", "--duration", repr(duration), "--currents",
                   "off", *args, "--arm-on-start", "--trajectory",
                   "paper-helix", "--log-dir", str(tmp), "--state-dir", str(tmp / "state"),
                   "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}", timeout=400)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return dict(read_csv(tmp / "sitl.csv")), dict(read_csv(tmp / "autopilot.csv")), proc.stdout


def tracking_rmse(si: dict, ap: dict) -> float:  # type: ignore[type-arg]
    """True position against the reference the controller flew, after 20 s of flight."""
    idx = np.searchsorted(si["t"], ap["t"])
    flying = np.isfinite(ap["x_d"])
    after = flying & (ap["t"] > ap["t"][flying][0] + 20.0)
    err = sum((si[a][idx] - ap[f"{a}_d"]) ** 2 for a in "xyz")[after]
    return float(np.sqrt(np.mean(err)))


def test_usbl_fixes_bound_the_horizontal_error(tmp_path: Path, figure) -> None:
    """NAV_SOURCE 1 with the USBL on (1 Hz, 0.3 m noise, 0.5 s latency, as GPS_INPUT), the
    plant on RK4 as in the sensor flight of test_nav_source.py (why: its docstring): the
    horizontal estimation error is at most 0.2 m RMSE (measured 0.008 m at the defaults of
    session 12, 0.007 m at session 10's; 0.015 m at EKF_ACC_NSE 0.03, 0.10 m before the
    thrusters' field was compensated) and bounded: its RMSE over 75-100 s exceeds that over
    50-75 s by at most what the fixes can resolve, the standard error of the mean of a
    window's 25 fixes, 0.3 / sqrt(25) = 0.06 m (measured 0.004 -> 0.010 m). A relative bound
    is no test at this size: a few millimetres of wander are tens of per cent."""
    si, ap, out = fly(tmp_path, 100.0, "NAV_SOURCE=1", "USBL_ENABLE=1", "SIM_INTEG=1")
    assert "USBL fixes 99" in out  # one a second, the first after its 0.5 s latency
    m = estimation_metrics(si, ap)
    assert m is not None
    h = np.hypot(m.error["x"], m.error["y"])

    def rmse(a: float, b: float) -> float:
        k = (m.t >= a) & (m.t < b)
        return float(np.sqrt(np.mean(h[k] ** 2)))

    assert m.horizontal_rmse <= 0.2, m.horizontal_rmse
    assert rmse(75, 100) <= rmse(50, 75) + 0.3 / math.sqrt(25), (rmse(50, 75), rmse(75, 100))
    figure(f"USBL fixes (lockstep helix, 100 s): horizontal estimation RMSE "
           f"{m.horizontal_rmse:.3f} m; 50-75 s {rmse(50, 75):.3f} m, 75-100 s "
           f"{rmse(75, 100):.3f} m")


def test_motion_capture_odometry_flies_within_three_times_the_ideal_state(
        tmp_path: Path, figure) -> None:
    """NAV_SOURCE 2: the IMU, magnetometer and depth on CAN and motion capture ODOMETRY at 50 Hz
    (1 mm, 2 mrad, 10 ms latency). The estimation error is at most 1 cm RMSE per position axis
    (measured 0.84/1.59/3.54 mm x/y/z, the output the controller flies on) and the true pose
    tracks the reference within 3x the RMSE of the same flight on the ideal state (NAV_SOURCE
    0, the INS solution): measured 1.97 mm against 1.39 mm (1.93 mm at session 10's process
    noise, 2.11 mm at EKF_ACC_NSE 0.03; 3.95
    mm before the output predictor's integral action, 1.18 mm before the output predictor).
    Both on the paper's plant (forward Euler, ERRATA 13), whose ideal-state figure that is: on
    RK4 the ideal state tracks to 0.03 mm, thirty times below the motion capture's own 1 mm
    noise, which no navigation from that sensor can get within 3x of (measured 1.17 mm
    against 0.033 mm)."""
    si, ap, _ = fly(tmp_path / "mocap", 60.0, "NAV_SOURCE=2")
    m = estimation_metrics(si, ap)
    assert m is not None
    assert max(m.rmse[a] for a in "xyz") <= 0.01, m.rmse
    si0, ap0, _ = fly(tmp_path / "ideal", 60.0, "NAV_SOURCE=0")
    mocap, ideal = tracking_rmse(si, ap), tracking_rmse(si0, ap0)
    assert mocap <= 3.0 * ideal, (mocap, ideal)
    figure(f"motion capture (NAV_SOURCE 2, lockstep helix, 60 s): estimation RMSE x/y/z "
           f"{m.rmse['x'] * 1e3:.2f}/{m.rmse['y'] * 1e3:.2f}/{m.rmse['z'] * 1e3:.2f} mm; "
           f"tracking {mocap * 1e3:.2f} mm against {ideal * 1e3:.2f} mm on the ideal state")


def test_fixes_on_the_ins_solution_are_said_ignored_once(stack) -> None:
    """NAV_SOURCE 0 flies on the INS solution: a driver's GPS_INPUT or ODOMETRY is not taken,
    and the ground station is told once per kind (not at the driver's rate)."""
    s, gcs = stack()
    for _ in range(5):
        gcs.mav.gps_input_send(1_000_000, 0, 0, 0, 0, 3, 0, 0, 0.0, 1.0, 1.0, 0, 0, 0, 0.1, 0.1,
                               0.1, 8)
    gcs.wait_text("GPS_INPUT ignored: NAV_SOURCE 0 flies on the INS solution")
    gcs.recv("HEARTBEAT", 2.0)
    assert sum("GPS_INPUT ignored" in t for t in gcs.texts) == 1
