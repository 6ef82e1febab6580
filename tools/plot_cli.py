"""``uuv-plot run.csv --out DIR``: the paper's Figs. 2-7 from a uuv-sim log."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from autopilot.cli_common import ArgumentParser, fail
from autopilot.links.csv_log import CsvLogError, read_csv
from autopilot.links.parm_file import ParamFileError, load_parm_files
from autopilot.vehicle import config

PROG = "uuv-plot"


def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog=PROG, description="Write the paper's Figs. 2-7 (PNG) from a run log.")
    ap.add_argument("log", help="CSV written by uuv-sim --log")
    ap.add_argument("--out", default="plots", metavar="DIR", help="output folder (default plots)")
    ap.add_argument("--params", nargs="+", default=[], metavar="FILE",
                    help=".parm files of the run (model for Fig. 3, thrust limit for Fig. 7)")
    args = ap.parse_args(argv)
    try:
        params = load_parm_files(args.params)
    except ParamFileError as exc:
        fail(PROG, str(exc))
    try:
        log = read_csv(args.log)
    except FileNotFoundError:
        fail(PROG, f"{args.log}: no such file")
    except (CsvLogError, OSError, UnicodeDecodeError) as exc:
        fail(PROG, f"{args.log}: cannot read log ({exc})" if not isinstance(exc, CsvLogError)
             else str(exc))
    from tools.figures import write_figures

    try:
        paths = write_figures(log, args.out, config.vehicle_model(params), params["THR_MAX"])
    except OSError as exc:
        fail(PROG, f"cannot write figures: {exc.filename}: {exc.strerror}", code=1)
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
