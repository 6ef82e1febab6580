"""Issue 18: the tilt authority against the printed law and the saturation-aware set, per seed,
with the physical limit of level flight and of a tilt up to ATT_TILT_MAX.

    python -m tools.tilt_study --seeds 1-20 [--markdown out/tilt.md]

Per seed: position RMSE after 20 s of the three controllers; the RMSE of the position plus
heading error (1 rad counted as 1 m) of the tilt row, so the heading is not traded away
silently; the tilt row's largest |roll| and |pitch| after 20 s and its chattering; and the
share of steps after 20 s that no thrusts within THR_MAX could hold, level (ψ = 0) and with
roll and pitch held anywhere within ±ATT_TILT_MAX (``sitl.physical_limit``). A summary
line per controller and the currents-off figures (RMSE, reaching time) precede it.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.cli_common import ArgumentParser
from autopilot.core.reference import paper_helix
from autopilot.links.parm_file import parse_parm
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import T_SETTLE, compute_metrics
from sitl.physical_limit import infeasible_at_every_tilt, infeasible_steps
from sitl.simulation import simulate
from tools.study import emit, parse_seeds, run_grid

ROOT = Path(__file__).resolve().parents[1]
SATURATION_AWARE = {"ASMC_ADAPT": 1.0, "ASMC_LEAK": 0.02, "ASMC_DOB_W": 16.0, "THR_ALLOC": 2.0}


def tilt_set() -> dict[str, float]:
    """params/tilt-authority.parm."""
    path = ROOT / "params" / "tilt-authority.parm"
    return {name: value for _, name, value in parse_parm(path.read_text(), str(path))}


VARIANTS = ("printed", "saturation-aware", "tilt authority")


def overrides(variant: str) -> dict[str, float]:
    return {"printed": {}, "saturation-aware": SATURATION_AWARE,
            "tilt authority": tilt_set()}[variant]


@dataclass(frozen=True)
class SeedResult:
    rmse: float
    rmse_pos_heading: float
    max_roll_deg: float
    max_pitch_deg: float
    chattering: float
    reach: float


def run(variant: str, currents: int, seed: int, duration: float = 100.0) -> SeedResult:
    p = ParamSet({**overrides(variant), "CUR_MODEL": float(currents), "SIM_SEED": float(seed)})
    r = simulate(p, duration)
    model = config.vehicle_model(p)
    m = compute_metrics(model, r.t, r.eta, r.eta_d, r.thrust, r.saturated, r.s, r.vc_ned)
    late = r.t >= T_SETTLE - 1e-9
    e_pos = np.sum((r.eta_d[late, :3] - r.eta[late, :3]) ** 2, axis=1)
    e_psi = np.angle(np.exp(1j * (r.eta_d[late, 5] - r.eta[late, 5])))
    att = np.degrees(np.abs(r.eta[late, 3:5])).max(axis=0)
    return SeedResult(m.rmse_pos, float(np.sqrt(np.mean(e_pos + e_psi ** 2))), float(att[0]),
                      float(att[1]), m.chattering, m.reach_time)


def limits(seed: int, duration: float = 100.0) -> tuple[float, float]:
    """Shares of the steps after 20 s no thrusts could hold: level, and tilted."""
    p = ParamSet({"CUR_MODEL": 2.0, "SIM_SEED": float(seed)})
    r = simulate(p, duration)
    model, geom = config.vehicle_model(p), config.thruster_geometry(p)
    late = r.t >= T_SETTLE - 1e-9
    refs = [paper_helix(t) for t in r.t[late]]
    ref = [np.array([getattr(x, a) for x in refs]) for a in ("eta", "eta_dot", "eta_ddot")]
    level = infeasible_steps(model, geom, ref[0], ref[1], ref[2], r.vc_ned[late])
    tilt_max = math.radians(tilt_set().get("ATT_TILT_MAX", 30.0))
    tilted = infeasible_at_every_tilt(model, geom, ref[0], ref[1], ref[2], r.vc_ned[late],
                                      tilt_max)
    return float(level.mean()), float(tilted.mean())


def _m(x: float) -> str:
    return f"{x:.3f}"


def tables(seeds: Sequence[int], off: dict[str, SeedResult],
           res: dict[str, list[SeedResult]], lim: list[tuple[float, float]]) -> str:
    printed = np.array([r.rmse for r in res["printed"]])
    lines = ["| controller | currents off: RMSE / reaching time | median RMSE | p90 RMSE | "
             "median RMSE position + heading | seeds worse than printed | max roll / pitch "
             "after 20 s | chattering median / max (N/step) |", "|" + "---|" * 8]
    for v in VARIANTS:
        rm = np.array([r.rmse for r in res[v]])
        ph = np.array([r.rmse_pos_heading for r in res[v]])
        o = off[v]
        worse = [s for s, a, b in zip(seeds, rm, printed, strict=True) if a > b]
        lines.append(
            f"| {v} | {o.rmse * 1000:.1f} mm / {o.reach:.2f} s | {_m(float(np.median(rm)))} m "
            f"| {_m(float(np.percentile(rm, 90)))} m | {_m(float(np.median(ph)))} | "
            f"{len(worse)}{' ' + str(worse) if worse else ''} | "
            f"{max(r.max_roll_deg for r in res[v]):.1f} / "
            f"{max(r.max_pitch_deg for r in res[v]):.1f} deg | "
            f"{np.median([r.chattering for r in res[v]]):.2f} / "
            f"{max(r.chattering for r in res[v]):.2f} |")
    lines += ["", "| seed | impossible level / tilted | printed (m) | saturation-aware (m) | "
              "tilt (m) | tilt: position + heading | tilt: max roll / pitch (deg) | tilt: "
              "chattering |", "|" + "---|" * 8]
    for i, s in enumerate(seeds):
        t = res["tilt authority"][i]
        lines.append(
            f"| {s} | {lim[i][0] * 100:.0f} % / {lim[i][1] * 100:.0f} % | "
            f"{_m(res['printed'][i].rmse)} | {_m(res['saturation-aware'][i].rmse)} | "
            f"{_m(t.rmse)} | {_m(t.rmse_pos_heading)} | {t.max_roll_deg:.1f} / "
            f"{t.max_pitch_deg:.1f} | {t.chattering:.2f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="python -m tools.tilt_study", description=__doc__)
    ap.add_argument("--seeds", default="1-20", help="A-B or a,b,c (default 1-20)")
    ap.add_argument("--markdown", metavar="FILE", help="also write the tables to FILE")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: expected A-B or a,b,c")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        off, res = run_grid(pool, run, VARIANTS, seeds)
        lim = list(pool.map(limits, seeds))
    emit(tables(seeds, off, res, lim), args.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
