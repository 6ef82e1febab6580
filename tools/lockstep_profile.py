"""Where the time of a lockstep SITL step goes: both processes timed at the stage boundaries.

``python -m tools.lockstep_profile [--duration 30] [--can-fd]`` starts ``uuv-autopilot`` and
``uuv-sitl`` as two real processes on the default virtual bus, as ``uuv-bench`` does, with
timers wrapped around the functions that bound each stage (nothing else changes), and prints
the median and mean of every stage of the round trip:

    plant step -> navigation sample -> publish (encode, 13 classic frames) -> transport ->
    autopilot: last frame -> decoded -> control step and RawCommand -> transport -> SITL: ESCs

Both processes read ``time.perf_counter`` (CLOCK_MONOTONIC on Linux), one clock for the host,
so a stage that starts in one process and ends in the other is measured directly. The
wrappers add about 1 us per wrapped call. Quote ratios of stages in one run: the shared
machine's speed drifts by up to 2x between runs.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import autopilot.process as proc
import sitl.sitl_process as sp
from autopilot.cli_common import ArgumentParser
from autopilot.links.can_node import CanNode
from autopilot.links.dronecan.messages import GlobalNavigationSolution, RawCommand
from sitl import sitl_cli
from sitl.plant_runner import PlantRunner
from tools.bench import AP_ARGS

SIDE = "--child-side"  # internal: how the tool starts its two instrumented children
STAGES = (  # (label, start column, end column) of the joined per-step table below
    ("plant step (SITL)", "s0", "s1"),
    ("navigation sample, bookkeeping (SITL)", "s1", "p0_next"),
    ("publish: encode + frames + sends (SITL)", "p0", "p1"),
    ("transport to the last frame (both)", "p1", "rx"),
    ("reassembly + decode (autopilot)", "rx", "h0"),
    ("control step + RawCommand (autopilot)", "h0", "h1"),
    ("transport back, answer decoded (both)", "h1", "ans"),
    ("ESC model (SITL)", "ans", "s0"),
)


def _wrap(owner: Any, name: str, before: Callable[..., None] | None = None,
          after: Callable[..., None] | None = None) -> None:
    f = getattr(owner, name)

    def timed(*args: Any, **kwargs: Any) -> Any:
        if before is not None:
            before(*args)
        out = f(*args, **kwargs)
        if after is not None:
            after(out, *args)
        return out

    setattr(owner, name, timed)


def _sitl_side(out: str, argv: list[str]) -> int:
    pc = time.perf_counter
    rows: list[tuple[float, ...]] = []
    cur: dict[str, float] = {}

    def nav_start(_self: Any, message: Any, *_: Any) -> None:
        if isinstance(message, GlobalNavigationSolution):
            cur["p0"] = pc()

    def nav_end(_out: Any, _self: Any, message: Any, *_: Any) -> None:
        if isinstance(message, GlobalNavigationSolution):
            cur["p1"] = pc()

    def answer(_self: Any, items: Any, *_: Any) -> None:
        if "ans" not in cur and any(isinstance(r.message, RawCommand) for r in items):
            cur["ans"] = pc()

    def step_start(*_: Any) -> None:
        cur["s0"] = pc()

    def step_end(*_: Any) -> None:
        if {"p0", "p1", "ans"} <= cur.keys():
            rows.append((cur["p0"], cur["p1"], cur["ans"], cur["s0"], pc()))
        cur.clear()

    _wrap(CanNode, "publish", nav_start, nav_end)
    _wrap(sp.SitlProcess, "_handle", answer)
    _wrap(PlantRunner, "step", step_start, step_end)
    try:
        return sitl_cli.main(argv)
    finally:
        np.save(out, np.array(rows).reshape(-1, 5))


def _autopilot_side(out: str, argv: list[str]) -> int:
    pc = time.perf_counter
    rows: list[tuple[float, float, float]] = []
    start: list[float] = [0.0]

    def handle_start(_self: Any, r: Any) -> None:
        start[0] = pc()

    def handle_end(_out: Any, _self: Any, r: Any) -> None:
        if isinstance(r.message, GlobalNavigationSolution):
            rows.append((r.timestamp, start[0], pc()))

    _wrap(proc.AutopilotProcess, "handle", handle_start, handle_end)
    try:
        return proc.main(argv)
    finally:
        np.save(out, np.array(rows).reshape(-1, 3))


def stage_table(sitl_rows: np.ndarray, ap_rows: np.ndarray) -> list[tuple[str, float, float]]:
    """(stage, median us, mean us) per stage, from the two processes' per-step timestamps."""
    p0, p1, ans, s0, s1 = sitl_rows.T
    rx, h0, h1 = ap_rows.T
    # the autopilot's answer to SITL step k is the one handled between p1[k] and ans[k]
    k = np.asarray(np.searchsorted(p0, h0)) - 1
    ok = (k >= 0) & (k < len(p0) - 1)
    k, rx, h0, h1 = k[ok], rx[ok], h0[ok], h1[ok]
    cols = {"p0": p0[k], "p1": p1[k], "ans": ans[k], "s0": s0[k], "s1": s1[k],
            "p0_next": p0[k + 1], "rx": rx, "h0": h0, "h1": h1}
    table = []
    for label, a, b in STAGES:
        d = (cols[b] - cols[a]) * 1e6
        table.append((label, float(np.median(d)), float(np.mean(d))))
    period = np.diff(p0)[k] * 1e6
    table.append(("step (navigation sample to the next)", float(np.median(period)),
                  float(np.mean(period))))
    return table


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == [SIDE]:  # a child: SIDE sitl|autopilot OUT.npy, then that program's flags
        side, out, rest = argv[1], argv[2], argv[3:]
        return _sitl_side(out, rest) if side == "sitl" else _autopilot_side(out, rest)
    ap = ArgumentParser(prog="python -m tools.lockstep_profile", description=__doc__.split(
        "\n")[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds (30)")
    ap.add_argument("--can-fd", action="store_true", help="CAN FD framing on both sides")
    args = ap.parse_args(argv)
    if not args.duration > 0:
        ap.error(f"--duration must be > 0, got {args.duration:g}")
    extra = ["--can-fd"] if args.can_fd else []
    me = [sys.executable, "-m", "tools.lockstep_profile"]
    with tempfile.TemporaryDirectory() as tmp:
        sitl_out, ap_out = str(Path(tmp) / "sitl.npy"), str(Path(tmp) / "ap.npy")
        ap_proc = subprocess.Popen([*me, SIDE, "autopilot", ap_out, *AP_ARGS,
                                    *extra], stdout=subprocess.DEVNULL)
        try:
            run = subprocess.run([*me, SIDE, "sitl", sitl_out, "--speedup", "0",
                                  "--duration", str(args.duration), *extra],
                                 capture_output=True, text=True, timeout=600)
        finally:
            ap_proc.send_signal(signal.SIGINT)
            ap_proc.wait(20)
        if run.returncode != 0 or not os.path.exists(ap_out):
            print(run.stdout + run.stderr, file=sys.stderr)
            return 1
        table = stage_table(np.load(sitl_out), np.load(ap_out))
    print(run.stdout.strip().splitlines()[-1])
    framing = "CAN FD" if args.can_fd else "classic CAN"
    print(f"lockstep step, {framing}, {args.duration:g} s: stage median / mean (us)")
    step_mean = table[-1][2]
    for label, med, mean in table:
        print(f"  {label:42s} {med:7.0f} {mean:7.0f}  {100 * mean / step_mean:4.0f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
