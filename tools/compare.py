"""ANTSMC vs PID side by side on the paper scenario: currents off and paper currents per seed.

``python -m tools.compare --seeds 1 2 3 [--markdown FILE]`` prints a Markdown table (the one in
docs/results.md). Runs are independent and spread over the CPU cores.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from autopilot.cli_common import ArgumentParser
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import RunMetrics, compute_metrics
from sitl.simulation import CONTROLLERS, simulate
from tools.study import emit

Case = tuple[str, str, int]  # controller, currents, seed


def run_case(case: Case, duration: float = 100.0) -> RunMetrics:
    controller, currents, seed = case
    p = ParamSet({"CUR_MODEL": 0 if currents == "off" else 2, "SIM_SEED": seed})
    r = simulate(p, duration, controller)
    return compute_metrics(config.vehicle_model(p), r.t, r.eta, r.eta_d, r.thrust, r.saturated,
                           r.s, r.vc_ned)


def table(cases: Sequence[Case], metrics: Sequence[RunMetrics]) -> str:
    deg = 180.0 / math.pi
    head = ("| controller | currents | seed | pos. RMSE (t >= 20 s) | max pos. err. | "
            "max att. err. phi/theta/psi (deg) | reach |s|<0.05 | saturated steps | "
            "chattering (N/step) | mean T^2 (N^2) | peak gamma X/Y/Z (N) |")
    lines = [head, "|" + "---|" * 11]
    for (ctrl, cur, seed), m in zip(cases, metrics, strict=True):
        reach = "n/a" if math.isnan(m.reach_time) else f"{m.reach_time:.2f} s"
        lines.append(
            f"| {ctrl} | {cur} | {seed if cur != 'off' else '-'} | {_length(m.rmse_pos)} | "
            f"{_length(m.max_pos_err)} | "
            f"{'/'.join(f'{a * deg:.2f}' for a in m.max_att_err)} | {reach} | "
            f"{m.sat_fraction * 100:.1f} % | {m.chattering:.3f} | {m.mean_sq_thrust:.1f} | "
            f"{'/'.join(f'{g:.1f}' for g in m.peak_disturbance[:3])} |"
        )
    return "\n".join(lines)


def _length(x: float) -> str:
    return f"{x * 1000:.2f} mm" if x < 0.1 else f"{x:.3f} m"


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m tools.compare", description=__doc__)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--markdown", metavar="FILE", help="also write the table to FILE")
    args = ap.parse_args(argv)
    cases: list[Case] = [(c, "off", 0) for c in CONTROLLERS]
    cases += [(c, "paper", s) for s in args.seeds for c in CONTROLLERS]
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        metrics = list(pool.map(run_case, cases, [args.duration] * len(cases)))
    emit(table(cases, metrics), args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
