"""``uuv-bench``: the performance table of docs/performance.md, measured here and now.

Each row is repeated (``--repeat``, default 3) and reported as median [min, max]; ratios are
taken within the same run. Rows: in-process 100 s run (the compiled loop, and the same
functions driven one step at a time from Python as uuv-autopilot and uuv-sitl drive them),
cost against the step size, Monte Carlo batches of 1, 10, 100 and 1,000 runs x 100 s (with
peak memory), ``uuv-sim --runs 1000`` with the printed law and with
params/saturation-aware.parm, two-process lockstep SITL over the default virtual bus, the
control latency in real time (navigation frame received -> RawCommand sent) on the INS solution,
on the onboard estimator (NAV_SOURCE 1: the IMU, magnetometer, depth and DVL in) and with the
tilt authority under the paper's currents (params/tilt-authority.parm, seed 6), and the
estimator's cost per IMU sample (tools/estimator_bench.py: a 100 s helix of simulated sensors,
everything the filter does divided by the IMU samples; issue 16 bounds it at 0.3 ms).
"""

from __future__ import annotations

import json
import re
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from autopilot.cli_common import ArgumentParser, stdout_may_close
from autopilot.vehicle.param_registry import ParamSet
from sitl.batch import simulate_batch_parallel
from sitl.simulation import simulate, simulate_stepwise
from tools.estimator_bench import measure as estimator_measure

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]

# the autopilot of the two-process rows: flies the paper's helix from its first sample,
# no ground station, no parameter file
AP_ARGS = ["--arm-on-start", "--trajectory", "paper-helix", "--no-mavlink", "--param-file",
           "none"]


def timed(fn: Callable[[], object], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def fmt(xs: list[float]) -> str:
    return f"{statistics.median(xs):.3f} s [{min(xs):.3f}, {max(xs):.3f}]"


def in_process(repeat: int, dt: float = 0.01, stepwise: bool = True
               ) -> tuple[list[float], list[float]]:
    """(compiled loop, step-by-step drivers) wall times of a 100 s paper-helix run."""

    p = ParamSet({"SIM_DT": dt})
    simulate(p, 1.0)  # load (or compile) outside the timing
    simulate_stepwise(p, 0.1)
    compiled = timed(lambda: simulate(p, 100.0), repeat)
    if not stepwise:
        return compiled, []
    return compiled, timed(lambda: simulate_stepwise(p, 100.0), max(1, repeat // 2))


def batch_child(n: int) -> None:
    """Run in a fresh process: one batch, print wall time and peak RSS as JSON."""
    import resource


    t0 = time.perf_counter()
    simulate_batch_parallel(ParamSet(), list(range(n)), 100.0)
    wall = time.perf_counter() - t0
    rss = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
              resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0  # KiB -> MiB
    print(json.dumps({"wall": wall, "rss_mib": rss}))


def batch(n: int, repeat: int) -> tuple[list[float], float]:
    walls, rss = [], 0.0
    for _ in range(repeat):
        out = subprocess.run([sys.executable, "-m", "tools.bench", "--batch-child", str(n)],
                             capture_output=True, text=True, check=True)
        d = json.loads(out.stdout.strip().splitlines()[-1])
        walls.append(d["wall"])
        rss = max(rss, d["rss_mib"])
    return walls, rss


def sim_runs(repeat: int, params: str | None) -> list[float]:
    """Wall times of ``uuv-sim --runs 1000`` (100 s each, paper currents), as a user runs it."""
    extra = [] if params is None else ["--params", params]
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([str(BIN / "uuv-sim"), "--runs", "1000", "--quiet", "--runs-csv",
                        "/dev/null", *extra], check=True, stdout=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
    return walls


def lockstep(repeat: int, duration: float = 100.0, fd: bool = False) -> list[float]:
    speeds = []
    extra = ["--can-fd"] if fd else []
    for _ in range(repeat):
        ap = subprocess.Popen([str(BIN / "uuv-autopilot"), *AP_ARGS, *extra],
                              stdout=subprocess.DEVNULL)
        try:
            out = subprocess.run([str(BIN / "uuv-sitl"), "--speedup", "0", "--duration",
                                  str(duration), *extra], capture_output=True, text=True,
                                 timeout=600)
        finally:
            ap.terminate()
            ap.wait(10)
        m = re.search(r"\(([\d.]+)x real time\)", out.stdout)
        speeds.append(float(m.group(1)) if m else float("nan"))
    return speeds


def latency(seconds: float = 20.0, estimator: bool = False, params: str | None = None) -> str:
    both: list[str] = []  # arguments for both processes
    if estimator:  # the sensors' frames and the DVL's TCP reports come in as well
        both = ["--set", "NAV_SOURCE=1", "--set", f"DVL_PORT={free_tcp_port()}", "--dvl-epoch",
                "0"]
    plant: list[str] = []
    if params is not None:  # both processes read the set; the paper's currents make it work
        both += ["--params", params]
        plant = ["--currents", "paper", "--seed", "6"]
    ap = subprocess.Popen([str(BIN / "uuv-autopilot"), *AP_ARGS, *both], stdout=subprocess.PIPE,
                          text=True)
    subprocess.run([str(BIN / "uuv-sitl"), "--speedup", "1", "--duration", str(seconds), *both,
                    *plant], capture_output=True, timeout=seconds * 3 + 30)
    ap.terminate()
    out, _ = ap.communicate(timeout=10)
    m = re.search(r"control latency (.*)", out)
    return m.group(1) if m else "n/a"


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def estimator_cost(repeat: int) -> str:
    estimator_measure(2.0)  # compiled or loaded outside the timing
    per = [estimator_measure(100.0, seed)["per_imu_sample"] for seed in range(1, repeat + 1)]
    return f"{statistics.median(per):.0f} us [{min(per):.0f}, {max(per):.0f}] per IMU sample"


@stdout_may_close
def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog="uuv-bench", description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="skip the 1,000-run batch")
    ap.add_argument("--batch-child", type=int, help=argparse_hidden())
    args = ap.parse_args(argv)
    if args.batch_child is not None:
        batch_child(args.batch_child)
        return 0
    r = args.repeat
    print(f"uuv-bench: {r} repetitions, median [min, max]")
    comp, step = in_process(r)
    mc, ms = statistics.median(comp), statistics.median(step)
    print(f"in-process paper-helix 100 s, dt 0.01 (10,000 steps): compiled loop {fmt(comp)}"
          f" = {100 / mc:,.0f}x real time; the same functions step by step from Python "
          f"(ControlLoop + PlantRunner, as uuv-autopilot and uuv-sitl) {fmt(step)} "
          f"({ms / mc:.0f}x slower)")
    for dt in (0.02, 0.005):
        t, _ = in_process(r, dt, stepwise=False)
        print(f"  step size {dt:g} s ({int(100 / dt)} steps): {fmt(t)}")
    sizes = (1, 10, 100) if args.quick else (1, 10, 100, 1000)
    for n in sizes:
        walls, rss = batch(n, r if n < 1000 else max(1, r - 1))
        med = statistics.median(walls)
        print(f"Monte Carlo batch {n:>4} runs x 100 s: {fmt(walls)} = "
              f"{n * 100 / med:,.0f}x real time in total; peak memory {rss:.0f} MiB")
    if not args.quick:
        printed = sim_runs(max(1, r - 1), None)
        aware = sim_runs(max(1, r - 1), str(ROOT / "params" / "saturation-aware.parm"))
        print(f"uuv-sim --runs 1000 (100 s each, paper currents): printed law {fmt(printed)}; "
              f"--params params/saturation-aware.parm {fmt(aware)} "
              f"({statistics.median(aware) / statistics.median(printed):.2f}x the printed law)")
    # Classic and FD runs alternate, so a burst of load on the shared machine hits both alike.
    # Each pair is normalised by a 100 s in-process run (the functions driven step by step from
    # Python: plant and control step, no I/O) timed just before it: the shared host's speed
    # drifts by 2x or more, and "one lockstep step costs N in-process steps" does not drift
    # with it.

    runs: dict[bool, list[float]] = {False: [], True: []}
    cost: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(r):
        base = timed(lambda: simulate_stepwise(ParamSet(), 100.0), 1)[0]
        for fd in (False, True):
            speed = lockstep(1, fd=fd)[0]
            runs[fd].append(speed)
            cost[fd].append((100.0 / speed) / base)
    for fd, label in ((False, "classic CAN"), (True, "CAN FD framing (--can-fd)")):
        speeds = runs[fd]
        print(f"two-process lockstep SITL, 100 s, default virtual bus, {label}: median "
              f"{statistics.median(speeds):.1f}x real time [{min(speeds):.1f}, "
              f"{max(speeds):.1f}]; a lockstep step costs "
              f"{statistics.median(cost[fd]):.1f} in-process steps [{min(cost[fd]):.1f}, "
              f"{max(cost[fd]):.1f}]")
    tilt = str(ROOT / "params" / "tilt-authority.parm")
    print(f"control latency, real time, nav frame received -> RawCommand sent: {latency()}; "
          f"on the onboard estimator (NAV_SOURCE 1): {latency(estimator=True)}; "
          f"with params/tilt-authority.parm under the paper's currents (seed 6): "
          f"{latency(params=tilt)}")
    print(f"onboard estimator (100 s helix of simulated sensors): {estimator_cost(r)}")
    return 0


def argparse_hidden() -> str:
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    sys.exit(main())
