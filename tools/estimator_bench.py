"""``python -m tools.estimator_bench``: the estimator's cost on this machine.

Times, in microseconds per call (median of ``--repeat`` runs of a 100 s helix flight with
the tests' simulated sensors, sitl/estimator_sim.py, pre-generated so that only the filter
is timed): ``predict`` (one IMU sample), each update kind, the replays that time-of-validity
fusion adds, and the total filter time per IMU sample (everything the filter does in the
flight divided by the number of IMU samples): the figure the issue bounds at 0.3 ms.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

import math  # noqa: E402

import numpy as np  # noqa: E402

from autopilot.core.angles import wrap_to_pi  # noqa: E402
from autopilot.vehicle.param_registry import ParamSet  # noqa: E402
from sitl.estimator_sim import Scenario, record, run  # noqa: E402
from sitl.simulation import simulate_on_sensors  # noqa: E402


def measure(duration: float = 100.0, seed: int = 1) -> dict[str, float]:
    """One flight: {name: microseconds per call} plus 'per_imu_sample' and counts."""
    sc = Scenario(seed=seed, duration=duration)
    est, events = record(sc)
    cost: dict[str, list[float]] = defaultdict(list)
    clock = time.perf_counter
    steps0 = est.replayed_steps
    t_all = 0.0
    for name, fn in events:
        t0 = clock()
        fn(est)
        d = clock() - t0
        cost[name].append(d)
        t_all += d
    n_imu = len(cost["predict"])
    out = {k: 1e6 * statistics.median(v) for k, v in cost.items()}
    out.update({f"{k}_mean": 1e6 * statistics.fmean(v) for k, v in cost.items()})
    out["per_imu_sample"] = 1e6 * t_all / n_imu
    out["replayed_steps_per_imu_sample"] = (est.replayed_steps - steps0) / n_imu
    return out


def accuracy(seeds: range, fix_period: float = float("inf")) -> None:
    """Per seed: horizontal drift / distance, depth RMSE, fraction within 2 sigma per axis;
    then pooled per seed set (the figures of docs/estimator.md)."""
    axes = {"x": 0, "y": 1, "z": 2, "phi": 3, "theta": 4, "psi": 5, "u": 6, "v": 7, "w": 8}
    pooled: list[np.ndarray] = []
    print("seed  drift%  depth_rmse_m  " + "  ".join(f"{k:>5s}" for k in axes))
    for seed in seeds:
        log = run(Scenario(seed=seed, fix_period=fix_period))
        t, e, sd = log.arrays()
        keep = t > 1.0
        w = np.abs(e[keep]) <= 2.0 * sd[keep]
        pooled.append(w)
        drift = 100.0 * math.hypot(e[-1, 0], e[-1, 1]) / log.distance
        zr = math.sqrt(float(np.mean(e[keep, 2] ** 2)))
        print(f"{seed:4d}  {drift:6.3f}  {zr:12.4f}  "
              + "  ".join(f"{float(np.mean(w[:, i])):5.3f}" for i in axes.values()))
    allw = np.concatenate(pooled)
    print("pool  " + " " * 22 + "  ".join(f"{float(np.mean(allw[:, i])):5.3f}"
                                          for i in axes.values()))


ONBOARD_AXES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w")


def onboard_fractions(seed: int, duration: float = 100.0,
                      overrides: dict[str, float] | None = None
                      ) -> tuple[np.ndarray, dict[str, float]]:
    """One closed-loop helix on the vehicle's own path (NAV_SOURCE 1 in process: the SITL's
    sensors, the links' decoders, the Navigator's filter with the vehicle's parameters,
    currents off, RK4): per 10 Hz sample after the start + 1 s, whether each axis's true error
    (the filter's own estimate, not the controller's smoothed one) is within 2 sigma; and the
    run's figures (true RMSE, horizontal estimation RMSE, drift)."""
    p = ParamSet()
    for name, value in (("NAV_SOURCE", 1), ("SIM_INTEG", 1), ("CUR_MODEL", 0),
                        ("SIM_SEED", seed), *(overrides or {}).items()):
        p.set(name, value)
    r, _ = simulate_on_sensors(p, duration)
    assert r.eta_filter is not None and r.nu_filter is not None and r.sd is not None
    every = max(1, int(round(0.1 / r.dt)))
    k = np.arange(int(round((r.t_start + 1.0) / r.dt)), r.t.size, every)
    e = np.empty((k.size, 9))
    e[:, 0:6] = r.eta_filter[k] - r.eta[k]
    e[:, 3:6] = wrap_to_pi(e[:, 3:6])
    e[:, 6:9] = r.nu_filter[k, 0:3] - r.nu[k, 0:3]
    within = np.abs(e) <= 2.0 * r.sd[k]
    fl = np.isfinite(r.eta_d[:, 0])
    after = fl & (r.t > r.t_start + 20.0)
    true = float(np.sqrt(np.mean(np.sum((r.eta[after, :3] - r.eta_d[after, :3]) ** 2, 1))))
    horiz = float(np.sqrt(np.mean(np.sum(e[:, 0:2] ** 2, 1))))
    dist = float(np.sum(np.hypot(np.diff(r.eta[fl, 0]), np.diff(r.eta[fl, 1]))))
    drift = float(np.hypot(*(r.eta_filter[-1, :2] - r.eta[-1, :2]))) / dist
    return within, {"true_rmse": true, "est_rmse_h": horiz, "drift_pct": 100 * drift}


def onboard(seeds: range, duration: float, overrides: dict[str, float]) -> None:
    """``--onboard``: onboard_fractions per seed, then pooled."""
    pooled = []
    print("seed  true_rmse  est_rmse_h  drift%  " + "  ".join(f"{a:>5s}" for a in ONBOARD_AXES))
    for seed in seeds:
        w, f = onboard_fractions(seed, duration, overrides)
        pooled.append(w)
        print(f"{seed:4d}  {f['true_rmse']:9.3f}  {f['est_rmse_h']:10.3f}  {f['drift_pct']:6.3f}  "
              + "  ".join(f"{float(np.mean(w[:, i])):5.3f}" for i in range(9)), flush=True)
    allw = np.concatenate(pooled)
    print("pool  " + " " * 31 + "  ".join(f"{float(np.mean(allw[:, i])):5.3f}"
                                          for i in range(9)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--accuracy", type=int, nargs=2, metavar=("FIRST", "LAST"),
                    help="instead: drift and consistency per seed FIRST..LAST")
    ap.add_argument("--onboard", type=int, nargs=2, metavar=("FIRST", "LAST"),
                    help="instead: consistency per seed of the vehicle's own estimator in the "
                    "closed-loop helix (uuv-sim's NAV_SOURCE 1 path)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="with --onboard: a parameter over the defaults (repeatable)")
    ap.add_argument("--fixes", action="store_true",
                    help="with --accuracy: USBL-style fixes at 1 Hz (0.3 m, 0.5 s late)")
    a = ap.parse_args(argv)
    if a.onboard:
        sets = dict(item.split("=", 1) for item in a.set)
        onboard(range(a.onboard[0], a.onboard[1] + 1), a.duration,
                {k: float(v) for k, v in sets.items()})
        return 0
    if a.accuracy:
        accuracy(range(a.accuracy[0], a.accuracy[1] + 1), 1.0 if a.fixes else float("inf"))
        return 0
    measure(2.0)  # compile / load outside the timing
    runs = [measure(a.duration, seed) for seed in range(1, a.repeat + 1)]
    for k in runs[0]:
        xs = [r[k] for r in runs]
        print(f"{k:32s} {statistics.median(xs):9.2f}  [{min(xs):.2f}, {max(xs):.2f}]")
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
