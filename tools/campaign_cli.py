"""``uuv-campaign FILE``: a Monte Carlo campaign over parameters, resumable.

The campaign file is TOML::

    duration = 100.0              # s per run
    scenario = "paper-helix"
    out = "campaign-out"          # folder for runs.csv, summary.txt, distribution.png
    [seeds]
    first = 1                     # seeds first ... first + count - 1 for every case
    count = 20
    [grid]                        # cartesian product of parameter values
    CUR_KAPPA = [0.3, 0.5]
    ASMC_K2_X = [0.8, 1.6]
    controller = ["antsmc", "pid"]  # optional: the controllers to compare (default antsmc)
    [random]                      # or / and: n cases drawn uniformly in ranges (seeded)
    n = 10
    seed = 7
    ASMC_KA_PSI = [0.5, 3.0]

Every case (one parameter set and controller) runs its seeds as one batch (``sitl.batch``:
the compiled run for every configuration), and its rows are
appended to ``runs.csv`` when the case is complete; a campaign started again skips the cases
already there, so an interrupted campaign loses at most the case in progress. SIGINT or
SIGTERM stops it at once: the worker processes (or the local Dask cluster's) are killed, the
complete cases stay in ``runs.csv``, one line says how many, and the exit code is 130 / 143.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import json
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from autopilot.cli_common import (
    ArgumentParser,
    Stopped,
    fail,
    raise_on_stop_signals,
    stdout_may_close,
    stop_signals_held,
)
from autopilot.vehicle.control_loop import CONTROLLERS
from autopilot.vehicle.failsafe import parameter_problems
from autopilot.vehicle.param_registry import ParamError, ParamSet
from sitl.batch import BatchResult, simulate_batch, simulate_batch_parallel
from sitl.campaign_report import distribution_plot, per_run_rows, summary

PROG = "uuv-campaign"


def load_campaign(path: Path) -> dict[str, Any]:
    try:
        spec = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read campaign file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    known = {"duration", "scenario", "out", "seeds", "grid", "random"}
    unknown = set(spec) - known
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    return spec


Case = dict[str, Any]  # parameter name -> float, and "controller" -> name when given


def cases(spec: dict[str, Any]) -> list[Case]:
    out: list[Case] = []
    grid = spec.get("grid", {})
    for name, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"grid.{name} must be a non-empty list of values, got {values!r}")
    names = sorted(grid)
    for combo in itertools.product(*(grid[n] for n in names)):
        out.append({n: v if n == "controller" else float(v)
                    for n, v in zip(names, combo, strict=True)})
    rnd = spec.get("random")
    if rnd:
        rng = np.random.default_rng(int(rnd.get("seed", 0)))
        ranges = {k: v for k, v in rnd.items() if k not in ("n", "seed")}
        if "controller" in ranges:
            raise ValueError("random.controller: the controller is chosen in [grid], not drawn")
        for _ in range(int(rnd.get("n", 0))):
            out.append({k: float(rng.uniform(lo, hi)) for k, (lo, hi) in sorted(ranges.items())})
    if not out:
        out.append({})
    for case in out:  # every case must be a valid parameter set: fail before running any
        case_setup(case)
    return out


def case_setup(case: Case) -> tuple[ParamSet, str]:
    """The parameters and the controller of a case (ValueError/ParamError when invalid)."""

    controller = case.get("controller", "antsmc")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller {controller!r} is not one of {', '.join(CONTROLLERS)}")
    params = ParamSet({k: v for k, v in case.items() if k != "controller"})
    problems = parameter_problems(params)  # what uuv-sim refuses, for the same reasons
    if problems:
        raise ValueError("; ".join(problems))
    return params, controller


def case_key(case: Case) -> str:
    return json.dumps(case, sort_keys=True)


def finished_cases(path: Path) -> set[str]:
    if not path.exists():
        return set()
    with open(path, newline="") as fh:
        return {row["case"] for row in csv.DictReader(fh)}


def stored(path: Path) -> tuple[int, int]:
    """The number of complete cases and of runs in a runs.csv."""
    if not path.exists():
        return 0, 0
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return len({r["case"] for r in rows}), len(rows)


def append_case(path: Path, case: Case, result: BatchResult) -> None:
    rows = per_run_rows(result)
    new = not path.exists()
    with open(path, "a", newline="") as fh:
        fields = ["case", *rows[0]]
        w = csv.DictWriter(fh, fieldnames=fields)
        if new:
            w.writeheader()
        for r in rows:
            w.writerow({"case": case_key(case),
                        **{k: repr(float(v)) if isinstance(v, float) else v
                           for k, v in r.items()}})


def read_all(path: Path) -> BatchResult:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))

    def col(name: str) -> np.ndarray:
        return np.array([float(r[name]) for r in rows])

    ax3, ax6 = ("phi", "theta", "psi"), ("x", "y", "z", "phi", "theta", "psi")
    return BatchResult(
        seeds=col("seed").astype(np.int64), rmse_pos=col("rmse_pos"),
        max_pos_err=col("max_pos_err"),
        max_att_err=np.column_stack([col(f"max_att_err_{a}") for a in ax3]),
        reach_time=col("reach_time"), sat_fraction=col("sat_fraction"),
        chattering=col("chattering"), mean_sq_thrust=col("mean_sq_thrust"),
        peak_disturbance=np.column_stack([col(f"peak_disturbance_{a}") for a in ax6]),
        exceeded_authority=col("exceeded_authority").astype(bool),
        final_eta=np.full((len(rows), 6), np.nan))


def run_case(case: Case, seeds: list[int], duration: float, scenario: str) -> BatchResult:
    """One case on a Dask worker: the same batch computation as locally."""

    params, controller = case_setup(case)
    return simulate_batch(params, seeds, duration, scenario, controller=controller)


def run_on_dask(where: str, pending: list[Case], seeds: list[int],
                duration: float, scenario: str, runs_csv: Path, done: list[Case]) -> None:
    """The pending cases on Dask; each complete case is appended to runs_csv (and to done) as
    it arrives."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        fail(PROG, "--dask needs the 'distributed' extra: pip install 'uuv-autopilot[distributed]'")
    cluster = None
    client = None
    try:
        if where == "local":
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(where)
        futures = {client.submit(run_case, case, seeds, duration, scenario, pure=False): case
                   for case in pending}
        for fut in as_completed(futures):
            result = fut.result()
            with stop_signals_held():  # a case is appended whole
                append_case(runs_csv, futures[fut], result)
                done.append(futures[fut])
    except Stopped:
        _stop_dask(client, cluster, local=where == "local")
        client = cluster = None
        raise
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _stop_dask(client: Any, cluster: Any, local: bool) -> None:
    """A stop: the local cluster's worker processes are killed first (a running case cannot be
    interrupted otherwise, and its nanny would wait for it), then the client and the cluster are
    closed, a second each; what Dask logs meanwhile (a nanny restarting its worker) is not
    shown. A remote cluster's running cases end on their own; the client's closing releases
    the rest."""
    import logging
    import multiprocessing

    # "distributed" and each logger below it that Dask's configuration gives a level of its
    # own (distributed.client: WARNING, whose "Couldn't gather 1 keys, rescheduling" a killed
    # worker's result would print): a child's own level is not its parent's
    for name in ["distributed", *logging.root.manager.loggerDict]:
        if name == "distributed" or name.startswith("distributed."):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    if local:
        for p in multiprocessing.active_children():  # the local workers
            p.kill()
    for closing in (client, cluster):
        if closing is not None:
            with contextlib.suppress(Exception):
                closing.close(timeout=1)
    if local:
        for p in multiprocessing.active_children():  # one a nanny restarted meanwhile
            p.kill()
            p.join(1)


@stdout_may_close
def main(argv: Sequence[str] | None = None) -> int:
    raise_on_stop_signals()  # SIGINT/SIGTERM: a one-line report and 130/143, no traceback
    try:
        return run(argv)
    except Stopped as stop:
        print(f"{PROG}: stopped by {stop.name} before any case ran", file=sys.stderr)
        return stop.exit_code


def run(argv: Sequence[str] | None) -> int:
    ap = ArgumentParser(prog=PROG, description="Run a resumable Monte Carlo campaign file.")
    ap.add_argument("file", type=Path)
    ap.add_argument("--out", type=Path, help="output folder (overrides the file's 'out')")
    ap.add_argument("--max-cases", type=int, help="stop after this many new cases")
    ap.add_argument("--dask", metavar="local|ADDRESS",
                    help="run the cases on Dask distributed (extra 'distributed'): 'local' starts "
                    "a two-worker cluster on 127.0.0.1, or give a scheduler address")
    args = ap.parse_args(argv)
    try:
        spec = load_campaign(args.file)
        todo = cases(spec)
    except (ValueError, ParamError, TypeError) as exc:
        fail(PROG, str(exc))
    duration = float(spec.get("duration", 100.0))
    seeds_spec = spec.get("seeds", {})
    first, count = int(seeds_spec.get("first", 1)), int(seeds_spec.get("count", 10))
    if count < 1 or not duration > 0:
        fail(PROG, "seeds.count must be >= 1 and duration > 0")
    seeds = list(range(first, first + count))
    out = args.out or Path(spec.get("out", "campaign-out"))
    out.mkdir(parents=True, exist_ok=True)
    runs_csv = out / "runs.csv"
    done = finished_cases(runs_csv)
    pending = [c for c in todo if case_key(c) not in done]
    print(f"{PROG}: {len(todo)} cases x {count} seeds; {len(todo) - len(pending)} already "
          f"finished, {len(pending)} to run", flush=True)
    from tqdm import tqdm

    if args.max_cases is not None:
        pending = pending[:args.max_cases]
    scenario = spec.get("scenario", "paper-helix")
    ran: list[Case] = []  # the cases completed (and appended) in this session
    try:
        if args.dask:
            run_on_dask(args.dask, pending, seeds, duration, scenario, runs_csv, ran)
        else:
            with tqdm(pending, desc="cases", unit="case", file=sys.stderr) as bar:
                for case in bar:
                    params, controller = case_setup(case)
                    result = simulate_batch_parallel(params, seeds, duration, scenario,
                                                     controller=controller)
                    with stop_signals_held():  # a case is appended whole
                        append_case(runs_csv, case, result)
                        ran.append(case)
        if runs_csv.exists():
            everything = read_all(runs_csv)
            text = summary(everything)
            (out / "summary.txt").write_text(text + "\n")
            distribution_plot(out / "distribution.png", everything)
            print(text)
    except Stopped as stop:
        kept, rows = stored(runs_csv)
        print(f"{PROG}: stopped by {stop.name} after {len(ran)} of {len(pending)} cases "
              f"({len(ran) * count} runs); {runs_csv} has {kept} complete cases ({rows} runs), "
              "run again to resume", file=sys.stderr)
        return stop.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
