"""``uuv-plot run.csv [more.csv ...] --out DIR``: the paper's Figs. 2-7 from run logs.

Several logs of one run (``uuv-stack --log-dir``: the SITL's ``sitl.csv`` and the autopilot's
``autopilot.csv``) are joined on t, each supplying the columns it knows. ``--metrics`` prints
the metrics table of ``uuv-sim`` for the (joined) log. Given a SITL log (the truth) and an
autopilot log flown on its onboard estimator (NAV_SOURCE 1, 2: the estimate with its standard
deviations), it also draws the estimation error with its 2-sigma band and, with
``--metrics``, prints the estimation error table and the drift per distance travelled.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from autopilot.cli_common import ArgumentParser, fail, stdout_may_close
from autopilot.links.csv_log import CsvLogError, merge_logs, read_csv
from autopilot.links.parm_file import ParamFileError, load_parm_files
from autopilot.vehicle import config
from sitl.estimation_metrics import estimation_metrics, format_estimation, has_estimate
from sitl.figures import write_estimation_figure, write_figures
from sitl.metrics import compute_metrics
from sitl.sim_cli import format_metrics

PROG = "uuv-plot"


@stdout_may_close
def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog=PROG, description="Write the paper's Figs. 2-7 (PNG) from run logs.")
    ap.add_argument("logs", nargs="+", metavar="LOG", help="CSV written by uuv-sim, uuv-sitl or "
                    "uuv-autopilot --log (several: joined on t)")
    ap.add_argument("--out", default="plots", metavar="DIR", help="output folder (default plots)")
    ap.add_argument("--params", nargs="+", default=[], metavar="FILE",
                    help=".parm files of the run (model for Fig. 3, thrust limit for Fig. 7)")
    ap.add_argument("--metrics", action="store_true", help="also print the metrics table")
    ap.add_argument("--no-figures", action="store_true", help="only --metrics")
    ap.add_argument("--armed", action="store_true",
                    help="only the rows where the controller was tracking a reference (a "
                    "ground-station flight: not the time before arming or after disarming)")
    args = ap.parse_args(argv)
    try:
        params = load_parm_files(args.params)
    except ParamFileError as exc:
        fail(PROG, str(exc))
    logs = []
    for path in args.logs:
        try:
            logs.append(read_csv(path))
        except FileNotFoundError:
            fail(PROG, f"{path}: no such file")
        except CsvLogError as exc:
            fail(PROG, str(exc))
        except (OSError, UnicodeDecodeError) as exc:
            fail(PROG, f"{path}: cannot read log ({exc})")
    log = logs[0] if len(logs) == 1 else merge_logs(logs)
    est = [g for g in logs if has_estimate(g)]
    truth = [g for g in logs if "sd_x" not in g]
    nav = estimation_metrics(truth[0], est[0]) if est and truth else None
    if args.armed and "x_d" in log:
        active = np.isfinite(log["x_d"])
        log = {k: v[active] for k, v in log.items()}
    if log["t"].size == 0:
        fail(PROG, "the logs have no rows in common" + (" while armed" if args.armed else ""))
    model = config.vehicle_model(params)
    if args.metrics:

        cols = {k: np.column_stack([log[c] for c in v]) for k, v in {
            "eta": ("x", "y", "z", "phi", "theta", "psi"),
            "eta_d": ("x_d", "y_d", "z_d", "phi_d", "theta_d", "psi_d"),
            "thrust": tuple(f"T{i}" for i in range(1, 7)),
            "s": ("s_x", "s_y", "s_z", "s_phi", "s_theta", "s_psi"),
            "vc": ("vc_n", "vc_e", "vc_d")}.items()}
        saturated = np.abs(cols["thrust"]) >= params["THR_MAX"] * (1 - 1e-12)
        m = compute_metrics(model, log["t"], cols["eta"], cols["eta_d"], cols["thrust"],
                            saturated, cols["s"], np.nan_to_num(cols["vc"]))
        print(format_metrics(m, f"{' + '.join(args.logs)} ({log['t'].size} rows)"))
        if nav is not None:
            print(format_estimation(nav))
    if not args.no_figures:

        try:
            paths = write_figures(log, args.out, model, params["THR_MAX"])
            if nav is not None:
                paths.append(write_estimation_figure(nav, args.out))
        except OSError as exc:
            fail(PROG, f"cannot write figures: {exc.filename}: {exc.strerror}", code=1)
        for p in paths:
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
