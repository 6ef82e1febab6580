"""``uuv-sim``: the in-process simulation (plant + ANTSMC/PID + mixer, no I/O but logs).

``--set NAV_SOURCE=1``: the controller flies on the onboard estimator fed by the simulated
sensors, in process and step by step (sitl/onboard_nav.py; the compiled kernel stays on the
ideal state); ``NAV_SOURCE=2`` the same with the motion capture's ODOMETRY in place of the
DVL, and ``USBL_ENABLE`` / ``MOCAP_ENABLE`` add their fixes, as in ``uuv-sitl``. The
metrics are then those of the flight from the moment the estimator's attitude, heading and
depth had converged and the trajectory began (as ``uuv-autopilot --arm-on-start``), plus the
estimation figures. ``--runs`` runs the seeds one after another (docs/sim.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from autopilot.cli_common import (
    ArgumentParser,
    Stopped,
    add_param_options,
    fail,
    params_from_args,
    raise_on_stop_signals,
    stdout_may_close,
    stop_signals_held,
)
from autopilot.core.angles import wrap_to_pi
from autopilot.core.currents import CURRENT_MODEL_NAMES
from autopilot.core.model import Vec
from autopilot.core.reference import TRAJECTORIES
from autopilot.links.csv_log import COLUMNS, rows_from_arrays, write_csv
from autopilot.links.parm_file import ParamFileError
from autopilot.vehicle import config
from autopilot.vehicle.failsafe import parameter_problems
from autopilot.vehicle.param_registry import ParamError, ParamSet
from sitl.batch import BatchResult, concat, result_from_rows, simulate_batch_parallel
from sitl.campaign_report import distribution_plot, summary, write_runs_csv
from sitl.figures import write_figures
from sitl.metrics import RunMetrics, compute_metrics, metric_vector
from sitl.simulation import (
    CONTROLLERS,
    INTEGRATOR_NAMES,
    SimResult,
    SimulationDiverged,
    simulate,
    simulate_on_sensors,
)

PROG = "uuv-sim"


def build_parser() -> ArgumentParser:
    ap = ArgumentParser(
        prog=PROG,
        description="Simulate the VTec U-IV in-process. Defaults reproduce section 4.1 of the "
        "paper: paper-helix, 100 s, dt 0.01 s, paper currents, forward Euler, ANTSMC.",
    )
    ap.add_argument("--scenario", choices=TRAJECTORIES, default="paper-helix")
    ap.add_argument("--duration", type=float, default=100.0, help="simulated time, s")
    ap.add_argument("--dt", type=float, help="step, s (parameter SIM_DT)")
    ap.add_argument("--currents", choices=tuple(CURRENT_MODEL_NAMES),
                    help="current model (parameter CUR_MODEL)")
    ap.add_argument("--seed", type=int, help="current noise seed (parameter SIM_SEED)")
    ap.add_argument("--controller", choices=CONTROLLERS, default="antsmc")
    ap.add_argument("--integrator", choices=INTEGRATOR_NAMES,
                    help="plant integrator (parameter SIM_INTEG)")
    add_param_options(ap)
    ap.add_argument("--log", metavar="CSV", help="write the run log (CSV schema in the README)")
    ap.add_argument("--plots", metavar="DIR", help="write the paper's Figs. 2-7 as PNGs")
    ap.add_argument("--quiet", action="store_true", help="do not print the metrics table")
    ap.add_argument("--runs", type=int, metavar="N",
                    help="Monte Carlo: N runs with seeds S ... S+N-1 (--seed S, default SIM_SEED), "
                    "over the CPU cores; writes --runs-csv, prints a summary")
    ap.add_argument("--runs-csv", metavar="CSV", default="runs.csv",
                    help="per-run metrics of --runs (default runs.csv)")
    ap.add_argument("--runs-plot", metavar="PNG", help="distribution plot of --runs")
    return ap


def resolve_params(args: argparse.Namespace) -> ParamSet:
    """Defaults, then --params files, then --set, then the explicit flags."""
    params = params_from_args(args)
    flags = {
        "SIM_DT": args.dt,
        "SIM_SEED": args.seed,
        "CUR_MODEL": None if args.currents is None else int(CURRENT_MODEL_NAMES[args.currents]),
        "SIM_INTEG": None if args.integrator is None
        else INTEGRATOR_NAMES.index(args.integrator),
    }
    for name, value in flags.items():
        if value is not None:
            params.set(name, value)
    return params


def format_metrics(m: RunMetrics, title: str) -> str:
    deg = 180.0 / math.pi
    rows = [
        ("position RMSE, t >= 20 s", f"{m.rmse_pos * 1000:.3f} mm"),
        ("max position error, t >= 20 s", f"{m.max_pos_err * 1000:.3f} mm"),
        ("max |e_phi|, |e_theta|, |e_psi|, t >= 20 s",
         ", ".join(f"{a * deg:.4f}" for a in m.max_att_err) + " deg"),
        ("reaching time, all |s_i| < 0.05",
         "n/a" if math.isnan(m.reach_time) else f"{m.reach_time:.2f} s"),
        ("thrust saturation fraction (steps)", f"{m.sat_fraction * 100:.2f} %"),
        ("chattering index", f"{m.chattering:.4f} N/step"),
        ("mean squared thrust", f"{m.mean_sq_thrust:.2f} N^2"),
        ("peak disturbance X, Y, Z", ", ".join(f"{g:.2f}" for g in m.peak_disturbance[:3]) + " N"),
        ("peak disturbance K, M, N",
         ", ".join(f"{g:.3f}" for g in m.peak_disturbance[3:]) + " N m"),
    ]
    width = max(len(r[0]) for r in rows)
    lines = [title, "-" * len(title)] + [f"{k:<{width}}  {v}" for k, v in rows]
    return "\n".join(lines)


SENSOR_MIN_DURATION = 2.0  # s: the estimator's 1 s static alignment and its convergence


def _flown(r: SimResult) -> tuple[slice, Vec]:
    """The steps from the trajectory's start, and their time since it."""
    k0 = int(round(r.t_start / r.dt))
    return slice(k0, None), r.t[k0:] - r.t_start


def result_metrics(params: ParamSet, r: SimResult) -> RunMetrics:
    """The run's metrics; on sensors, of the flight from the trajectory's start."""
    k, t = _flown(r)
    return compute_metrics(config.vehicle_model(params), t, r.eta[k], r.eta_d[k], r.thrust[k],
                           r.saturated[k], r.s[k], r.vc_ned[k])


def format_navigation(r: SimResult, source: int) -> str:
    """On sensors: the estimation error (estimate - truth) and drift after the start."""
    assert r.eta_hat is not None and r.nu_hat is not None
    k, t = _flown(r)
    err = r.eta_hat[k] - r.eta[k]
    horiz = np.hypot(err[:, 0], err[:, 1])
    dist = float(np.sum(np.hypot(np.diff(r.eta[k, 0]), np.diff(r.eta[k, 1]))))
    speed = r.nu_hat[k, :3] - r.nu[k, :3]
    deg = 180.0 / math.pi
    psi = wrap_to_pi(err[:, 5])
    rows = [
        ("attitude converged, trajectory start", f"{r.t_start:.2f} s"),
        ("horizontal estimation error RMSE", f"{math.sqrt(float(np.mean(horiz ** 2))):.4f} m"),
        ("depth estimation error RMSE", f"{math.sqrt(float(np.mean(err[:, 2] ** 2))) * 1000:.2f}"
                                        " mm"),
        ("heading estimation error RMSE",
         f"{math.sqrt(float(np.mean(psi ** 2))) * deg:.3f} deg"),
        ("body velocity error RMSE (u, v, w)",
         ", ".join(f"{math.sqrt(float(np.mean(speed[:, i] ** 2))) * 1000:.2f}"
                   for i in range(3)) + " mm/s"),
        ("horizontal drift at the end",
         f"{horiz[-1]:.3f} m over {dist:.1f} m ({100 * horiz[-1] / max(dist, 1e-9):.2f} %)"),
    ]
    title = f"navigation on sensors (NAV_SOURCE {source}), {t[-1] + r.dt:g} s flown"
    width = max(len(a) for a, _ in rows)
    return "\n".join([title, "-" * len(title)] + [f"{a:<{width}}  {b}" for a, b in rows])


@stdout_may_close
def main(argv: Sequence[str] | None = None) -> int:
    raise_on_stop_signals()  # SIGINT/SIGTERM: a one-line report and 130/143, no traceback
    try:
        return run(build_parser().parse_args(argv))
    except Stopped as stop:
        print(f"{PROG}: stopped by {stop.name}; nothing written", file=sys.stderr)
        return stop.exit_code


def run(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.duration) and args.duration > 0):
        fail(PROG, f"--duration must be a positive number of seconds, got {args.duration:g}")
    try:
        params = resolve_params(args)
    except (ParamError, ParamFileError) as exc:
        fail(PROG, str(exc))

    problems = parameter_problems(params)
    if problems:
        fail(PROG, "; ".join(problems))
    source = int(params["NAV_SOURCE"])
    if source != 0 and args.duration <= SENSOR_MIN_DURATION:
        fail(PROG, f"--duration must exceed {SENSOR_MIN_DURATION:g} s with NAV_SOURCE {source} "
                   f"(the estimator aligns at rest first), got {args.duration:g}")
    if source != 0 and int(params["SIM_INTEG"]) == 0:
        print(f"{PROG}: note: NAV_SOURCE {source} on the Euler plant (SIM_INTEG 0): under "
              "the paper's currents its roll and yaw loops limit-cycle on sensors (not on "
              "RK4); fly sensors with --integrator rk4 (docs/sim.md)", file=sys.stderr)
    if args.runs is not None:
        return run_batch(args, params)
    if args.duration < params["SIM_DT"]:
        fail(PROG, f"--duration {args.duration:g} s is shorter than one step "
                   f"({params['SIM_DT']:g} s)")
    try:
        if source != 0:
            result, nav = simulate_on_sensors(params, args.duration, args.controller,
                                              args.scenario)
            if not args.quiet:
                print(format_navigation(result, source) + "\n" + nav.summary() + "\n")
        else:
            result = simulate(params, args.duration, args.controller, args.scenario)
    except SimulationDiverged as exc:
        fail(PROG, f"simulation diverged: {exc}", code=1)
    try:
        write_outputs(args, params, result)
    except Stopped as stop:
        print(f"{PROG}: stopped by {stop.name} while writing the run's outputs (they may be "
              "incomplete)", file=sys.stderr)
        return stop.exit_code
    return 0


def write_outputs(args: argparse.Namespace, params: ParamSet, result: SimResult) -> None:
    metrics = result_metrics(params, result)
    if not args.quiet:
        currents = {0: "off", 1: "constant", 2: "paper"}[int(params["CUR_MODEL"])]
        title = (f"{args.scenario}, {args.duration:g} s, dt {params['SIM_DT']:g} s, "
                 f"{args.controller}, currents {currents}, seed {int(params['SIM_SEED'])}, "
                 f"{INTEGRATOR_NAMES[int(params['SIM_INTEG'])]}")
        print(format_metrics(metrics, title))
    try:
        if args.log:
            write_csv(args.log, rows_from_arrays(result.t, result.eta, result.nu, result.eta_d,
                                                 result.thrust, result.K1, result.s, result.vc_ned))
        if args.plots:
            paths = write_figures(result_to_log(result), args.plots, config.vehicle_model(params))
            if not args.quiet:
                print(f"wrote {len(paths)} figures to {args.plots}")
    except OSError as exc:
        fail(PROG, f"cannot write output: {exc.filename}: {exc.strerror}", code=1)


def run_batch(args: argparse.Namespace, params: ParamSet) -> int:

    if args.runs < 1:
        fail(PROG, f"--runs must be at least 1, got {args.runs}")
    if args.log or args.plots:
        fail(PROG, "--log and --plots are for single runs; --runs writes --runs-csv")
    first = int(params["SIM_SEED"])
    seeds = list(range(first, first + args.runs))
    if int(params["NAV_SOURCE"]) != 0:
        return run_batch_on_sensors(args, params, seeds)
    n_steps = int(round(args.duration / params["SIM_DT"]))
    columns: dict[str, float | str] = {"controller": args.controller, **{
        n: params[n] for n in ("CUR_MU", "CUR_KAPPA", "CUR_SIGMA", "SIM_DT", "SIM_INTEG",
                               "ASMC_ADAPT", "ASMC_LEAK", "ASMC_DOB_W", "THR_ALLOC",
                               "GUID_CUR_HDG")}}
    from tqdm import tqdm

    parts: list[BatchResult] = []  # the runs finished so far: what a stop writes
    written = False
    try:
        with tqdm(total=n_steps, desc=f"{args.runs} runs", unit="step", disable=args.quiet,
                  file=sys.stderr) as bar:

            def progress(done: int) -> None:
                bar.update(max(0, min(done, n_steps) - bar.n))

            result = simulate_batch_parallel(params, seeds, args.duration, args.scenario,
                                             progress=progress, controller=args.controller,
                                             finished=parts.append)
        try:
            with stop_signals_held():  # the CSV is written whole
                write_runs_csv(args.runs_csv, result, columns)
                written = True
            if args.runs_plot:
                distribution_plot(args.runs_plot, result)
        except OSError as exc:
            fail(PROG, f"cannot write output: {exc.filename}: {exc.strerror}", code=1)
        if not args.quiet:
            print(summary(result))
    except Stopped as stop:
        return stopped_batch(stop, args, parts, columns, written)
    return 0


def run_batch_on_sensors(args: argparse.Namespace, params: ParamSet, seeds: list[int]) -> int:
    """--runs with NAV_SOURCE 1 or 2: the stepwise runs on sensors, one seed after another (each
    seed draws the sensors' noise, the current and the turn-on biases); the same CSV and
    summary as the compiled campaigns, the metrics from each run's trajectory start."""
    columns: dict[str, float | str] = {"controller": args.controller,
                                       "NAV_SOURCE": float(params["NAV_SOURCE"])}
    rows = []
    model = config.vehicle_model(params)
    try:
        for seed in seeds:
            p = params.copy()
            p.set("SIM_SEED", seed)
            try:
                r, _ = simulate_on_sensors(p, args.duration, args.controller, args.scenario)
            except SimulationDiverged as exc:
                fail(PROG, f"seed {seed}: simulation diverged: {exc}", code=1)
            k, t = _flown(r)
            rows.append(metric_vector(model, t, r.eta[k], r.eta_d[k], r.thrust[k],
                                      r.saturated[k], r.s[k], r.vc_ned[k]))
            if not args.quiet:
                line = format_navigation(r, int(p["NAV_SOURCE"])).splitlines()[3]
                print(f"seed {seed}: {line.strip()}", file=sys.stderr)
    except Stopped as stop:
        print(f"{PROG}: stopped by {stop.name} after {len(rows)} of {len(seeds)} runs; "
              "nothing written", file=sys.stderr)
        return stop.exit_code
    result = result_from_rows(seeds, np.array(rows))
    try:
        with stop_signals_held():
            write_runs_csv(args.runs_csv, result, columns)
        if args.runs_plot:
            distribution_plot(args.runs_plot, result)
    except OSError as exc:
        fail(PROG, f"cannot write output: {exc.filename}: {exc.strerror}", code=1)
    if not args.quiet:
        print(summary(result))
    return 0


def stopped_batch(stop: Stopped, args: argparse.Namespace, parts: list[BatchResult],
                  columns: dict[str, float | str], written: bool) -> int:
    """A stopped --runs: the runs that finished go to --runs-csv (in seed order; no summary, no
    plot) unless they are there already, and one line says how many and where."""

    done = sum(len(p.seeds) for p in parts)
    head = f"{PROG}: stopped by {stop.name} after {done} of {args.runs} runs"
    if not parts:
        print(f"{head}; nothing written", file=sys.stderr)
        return stop.exit_code
    try:
        if not written:
            write_runs_csv(args.runs_csv, concat(sorted(parts, key=lambda p: int(p.seeds[0]))),
                           columns)
    except OSError as exc:
        print(f"{head}; cannot write {exc.filename}: {exc.strerror}", file=sys.stderr)
    else:
        print(f"{head}; those {done} are in {args.runs_csv}", file=sys.stderr)
    return stop.exit_code


def result_to_log(r: SimResult) -> dict[str, np.ndarray]:

    rows = rows_from_arrays(r.t, r.eta, r.nu, r.eta_d, r.thrust, r.K1, r.s, r.vc_ned)
    return {name: rows[:, i] for i, name in enumerate(COLUMNS)}


if __name__ == "__main__":
    sys.exit(main())
