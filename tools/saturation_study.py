"""Beyond the paper: the printed ANTSMC, the saturation-aware variants and the PID baseline on
the paper's scenario, currents off and the paper's currents over many seeds, side by side.

    python -m tools.saturation_study --seeds 1-20 [--markdown out/saturation.md]

Columns per controller: median and p90 position RMSE after 20 s, seeds under 5 cm, median
chattering index, saturation fraction and mean squared thrust; and the physical limit
(``sitl.physical_limit``): the median share of steps after 20 s where no thrusts could have
held the reference against the current (with the heading free: at any heading), and the
median RMSE over the steps where holding was possible. A per-seed table follows. Runs are
independent, spread over the CPU cores.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from autopilot.cli_common import ArgumentParser
from autopilot.core.reference import paper_helix
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import T_SETTLE, compute_metrics
from sitl.physical_limit import infeasible_at_every_heading, infeasible_steps
from sitl.simulation import simulate
from tools.study import emit, parse_seeds, run_grid

# = params/saturation-aware.parm
IMPROVED = {"ASMC_ADAPT": 1.0, "ASMC_LEAK": 0.02, "ASMC_DOB_W": 16.0, "THR_ALLOC": 2.0}
OBSERVER_ONLY = {"ASMC_ADAPT": 1.0, "ASMC_LEAK": 0.02, "ASMC_DOB_W": 16.0}
VARIANTS: dict[str, tuple[str, dict[str, float]]] = {
    "ANTSMC as printed": ("antsmc", {}),
    "saturation-aware ANTSMC (adaptation + observer + least-squares allocation)": (
        "antsmc", IMPROVED),
    "  same, heading free: surge along the current's force": ("antsmc",
                                                      {**IMPROVED, "GUID_CUR_HDG": 1.0}),
    "  adaptation + observer, thrusters clipped": ("antsmc", OBSERVER_ONLY),
    "  adaptation + observer, priority allocation (attitude first)": (
        "antsmc", {**OBSERVER_ONLY, "THR_ALLOC": 1.0}),
    "computed-torque PID": ("pid", {}),
}


@dataclass(frozen=True)
class SeedResult:
    rmse: float
    max_att_deg: float
    chattering: float
    sat_fraction: float
    mean_sq_thrust: float
    reach: float
    infeasible: float  # share of steps after 20 s
    rmse_feasible: float  # over the steps after 20 s where holding was possible


def run(variant: str, currents: int, seed: int, duration: float = 100.0) -> SeedResult:
    controller, over = VARIANTS[variant]
    p = ParamSet({**over, "CUR_MODEL": float(currents), "SIM_SEED": float(seed)})
    r = simulate(p, duration, controller)
    model, geom = config.vehicle_model(p), config.thruster_geometry(p)
    m = compute_metrics(model, r.t, r.eta, r.eta_d, r.thrust, r.saturated, r.s, r.vc_ned)
    refs = [paper_helix(t) for t in r.t]
    ref = [np.array([getattr(x, a) for x in refs]) for a in ("eta", "eta_dot", "eta_ddot")]
    late = r.t >= T_SETTLE - 1e-9
    # the physical limit of the paper's reference; heading free: whichever way it faced
    free = over.get("GUID_CUR_HDG") == 1.0
    limit = infeasible_at_every_heading if free else infeasible_steps
    bad = np.zeros(len(r.t), dtype=bool)
    bad[late] = limit(model, geom, ref[0][late], ref[1][late], ref[2][late], r.vc_ned[late])
    err = np.linalg.norm(r.eta[:, :3] - r.eta_d[:, :3], axis=1)
    ok = late & ~bad
    return SeedResult(m.rmse_pos, math.degrees(max(m.max_att_err)), m.chattering,
                      m.sat_fraction, m.mean_sq_thrust, m.reach_time, float(bad[late].mean()),
                      float(np.sqrt(np.mean(err[ok] ** 2))) if ok.any() else math.nan)


def _len(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x * 1000:.1f} mm" if x < 0.1 else f"{x:.3f} m"


def tables(seeds: Sequence[int], off: dict[str, SeedResult],
           paper: dict[str, list[SeedResult]]) -> str:
    lines = [
        f"Paper scenario (helix, 100 s, dt 0.01 s, forward Euler); paper currents over seeds "
        f"{seeds[0]}-{seeds[-1]} ({len(seeds)} seeds).", "",
        "| controller | currents off: RMSE after 20 s / reaching time | median RMSE | p90 RMSE "
        "| seeds under 5 cm | median chattering (N/step) | median saturated steps | median "
        "mean T^2 (N^2) | median max attitude error | physically impossible steps (median) "
        "| median RMSE where holding was possible |",
        "|" + "---|" * 11]
    for name, res in paper.items():
        rm = np.array([r.rmse for r in res])
        o = off[name]
        reach = "n/a" if math.isnan(o.reach) else f"{o.reach:.2f} s"
        lines.append(
            f"| {name.strip()} | {_len(o.rmse)} / {reach} | {_len(float(np.median(rm)))} | "
            f"{_len(float(np.percentile(rm, 90)))} | {int((rm < 0.05).sum())} of {len(rm)} | "
            f"{np.median([r.chattering for r in res]):.2f} | "
            f"{np.median([r.sat_fraction for r in res]) * 100:.0f} % | "
            f"{np.median([r.mean_sq_thrust for r in res]):.0f} | "
            f"{np.median([r.max_att_deg for r in res]):.1f} deg | "
            f"{np.median([r.infeasible for r in res]) * 100:.0f} % | "
            f"{_len(float(np.nanmedian([r.rmse_feasible for r in res])))} |")
    names = list(paper)
    lines += ["", "Per seed: position RMSE after 20 s (share of physically impossible steps).",
              "", "| seed | impossible | " + " | ".join(n.strip() for n in names) + " |",
              "|" + "---|" * (len(names) + 2)]
    for i, seed in enumerate(seeds):
        first = paper[names[0]][i]
        lines.append(f"| {seed} | {first.infeasible * 100:.0f} % | "
                     + " | ".join(_len(paper[n][i].rmse) for n in names) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m tools.saturation_study", description=__doc__)
    ap.add_argument("--seeds", default="1-20", help="A-B or a,b,c (default 1-20)")
    ap.add_argument("--markdown", metavar="FILE", help="also write the tables to FILE")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: expected A-B or a,b,c")
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        off, paper = run_grid(pool, run, list(VARIANTS), seeds)
    emit(tables(seeds, off, paper), args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
