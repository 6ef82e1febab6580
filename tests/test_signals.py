"""Stop signals to real processes (issue 14).

SIGINT and SIGTERM end ``uuv-sim --runs`` and ``uuv-campaign`` (local worker processes, or a
local Dask cluster) within 2 s: one line saying how many runs finished and where they are,
exit code 130 / 143, and no process of theirs left running. The stack, the SITL and the
autopilot stop as cleanly when the signal comes during their start-up.

Each command runs in its own process group, as a terminal or ``timeout`` runs a job: a
terminal's Ctrl-C reaches the whole group, ``kill`` and service managers the parent. Every
descendant is recorded from /proc while the command runs; after the stop none may be alive.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from autopilot import cli_common
from autopilot.cli_common import (
    Stopped,
    hold_stop_signals,
    on_stop_signals,
    raise_on_stop_signals,
    stop_signals_held,
)
from autopilot.links.parm_file import load_parm_files
from sitl.batch import simulate_batch, simulate_batch_parallel
from tools import campaign_cli

BIN = Path(sys.executable).parent
CHANNEL = "ff01::7575:7699"  # a CAN group of these tests' own (not the default bus)
STOP_WITHIN = 2.0  # s from the signal to the last process gone (the bound)


def _children(pid: int) -> list[int]:
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _stat(pid: int) -> tuple[str, str] | None:
    """(state, start time) of a process, or None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], fields[19]


class Job:
    """A console script in its own process group, its output collected (bytes, as progress
    bars write partial lines) and its descendants recorded every few milliseconds."""

    def __init__(self, name: str, *args: str, cwd: Path | None = None) -> None:
        self.name = name
        self.p = subprocess.Popen([str(BIN / name), *args], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, cwd=cwd, start_new_session=True,
                                  env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self.started = time.monotonic()
        self._out = {"stdout": bytearray(), "stderr": bytearray()}
        self._lock = threading.Lock()
        self.seen: dict[int, str] = {}  # descendant pid -> its start time (pids are reused)
        self._readers = [threading.Thread(target=self._read, args=(k,), daemon=True)
                         for k in self._out]
        self._watcher = threading.Thread(target=self._watch, daemon=True)
        for t in (*self._readers, self._watcher):
            t.start()

    def _read(self, key: str) -> None:
        stream = getattr(self.p, key)
        while chunk := stream.read1(4096):
            with self._lock:
                self._out[key] += chunk

    def _watch(self) -> None:
        while self.p.poll() is None:
            todo = [self.p.pid]
            while todo:
                for c in _children(todo.pop()):
                    st = _stat(c)
                    if st is not None and c not in self.seen:
                        self.seen[c] = st[1]
                    todo.append(c)
            time.sleep(0.005)

    def text(self, key: str) -> str:
        with self._lock:
            return self._out[key].decode(errors="replace")

    def lines(self, key: str) -> list[str]:
        """Output lines; a progress bar's redraws (carriage returns) are lines too."""
        return [s for s in re.split(r"[\r\n]+", self.text(key)) if s.strip()]

    def wait_until(self, ok: object, what: str, timeout: float = 30.0) -> None:
        assert callable(ok)
        end = time.monotonic() + timeout
        while not ok():
            if self.p.poll() is not None or time.monotonic() > end:
                raise AssertionError(f"{self.name}: {what} did not happen (rc "
                                     f"{self.p.poll()}):\n{self.text('stdout')}"
                                     f"\n{self.text('stderr')}")
            time.sleep(0.01)

    def stop(self, sig: int, group: bool) -> tuple[int, float]:
        """Send sig to the parent or its whole group; the exit code, and the seconds until
        the parent and every recorded descendant are gone."""
        t0 = time.monotonic()
        if group:
            os.killpg(self.p.pid, sig)
        else:
            self.p.send_signal(sig)
        rc = self.p.wait(timeout=30)
        while self.alive() and time.monotonic() - t0 < 10:
            time.sleep(0.005)
        elapsed = time.monotonic() - t0
        self._watcher.join(5)
        for t in self._readers:
            t.join(5)
        return rc, elapsed

    def alive(self) -> list[int]:
        """Recorded descendants still running (a zombie has ended; a reused pid is another)."""
        out = []
        for pid, start in self.seen.items():
            st = _stat(pid)
            if st is not None and st[1] == start and st[0] != "Z":
                out.append(pid)
        return out

    def kill_all(self) -> None:
        with_group = self.p.poll() is None
        for pid in self.alive():
            os.kill(pid, signal.SIGKILL)
        if with_group:
            os.killpg(self.p.pid, signal.SIGKILL)
        self.p.wait(timeout=10)


@pytest.fixture
def jobs() -> Iterator[list[Job]]:
    """Jobs a test starts; whatever of them is left is killed afterwards (and fails the test
    through its own assertions first)."""
    started: list[Job] = []
    yield started
    for j in started:
        j.kill_all()


def start(jobs: list[Job], name: str, *args: str, cwd: Path | None = None) -> Job:
    j = Job(name, *args, cwd=cwd)
    jobs.append(j)
    return j


def exit_code(sig: int) -> int:
    return 128 + sig  # 130 for SIGINT, 143 for SIGTERM


def no_traceback(j: Job) -> None:
    text = j.text("stdout") + j.text("stderr")
    assert "Traceback" not in text and "Error" not in text, text


# -- uuv-sim --runs ----------------------------------------------------------------------------

SAT_AWARE = str(Path(__file__).parent.parent / "params" / "saturation-aware.parm")
STEPS = re.compile(r"\| *(\d+)/(\d+) \[")


def bar_steps(j: Job) -> int:
    """Steps the progress bar shows (each task adds its share when it is done)."""
    return max((int(m.group(1)) for m in STEPS.finditer(j.text("stderr"))), default=0)


@pytest.mark.parametrize(("sig", "group"), [(signal.SIGTERM, False), (signal.SIGINT, True),
                                            (signal.SIGTERM, True)],
                         ids=["SIGTERM-parent", "SIGINT-group", "SIGTERM-group"])
def test_sim_runs_stop_keeps_finished_runs(jobs: list[Job], tmp_path: Path, sig: int,
                                           group: bool) -> None:
    # 2000 saturation-aware runs of 100 s, compiled (milliseconds each): 16 tasks of 125 runs
    # on the 2 worker processes (sitl.batch._task_size), each task adding 10000/16 = 625 steps
    # to the bar, a run's share as the run ends, the last just before the task's result. At
    # most one task per worker is unfinished, so a bar at >= 2500 steps (4 tasks) means the
    # parent holds >= 4 - 2 tasks' results when the signal goes.
    runs_csv = tmp_path / "runs.csv"
    j = start(jobs, "uuv-sim", "--runs", "2000", "--seed", "40", "--params", SAT_AWARE,
              "--runs-csv", str(runs_csv))
    j.wait_until(lambda: bar_steps(j) >= 2500, "four finished tasks")
    assert len(j.seen) >= 2  # the worker processes
    rc, elapsed = j.stop(sig, group)
    assert rc == exit_code(sig), j.text("stderr")
    assert elapsed < STOP_WITHIN and j.alive() == []
    no_traceback(j)
    assert j.text("stdout") == ""  # no summary
    stops = [s for s in j.lines("stderr") if "stopped" in s]
    assert stops == [j.lines("stderr")[-1]]  # one line, the last one
    m = re.fullmatch(rf"uuv-sim: stopped by {signal.Signals(sig).name} after (\d+) of 2000 "
                     rf"runs; those (\d+) are in {re.escape(str(runs_csv))}", stops[0])
    assert m, stops[0]
    with open(runs_csv, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert int(m.group(1)) == int(m.group(2)) == len(rows) >= 2 * 125
    seeds = [int(r["seed"]) for r in rows]
    assert seeds == sorted(set(seeds)) and 40 <= seeds[0] and seeds[-1] < 2040
    # the rows are the runs of their seeds (the batch's own computation, not partial work)
    ref = simulate_batch(load_parm_files([SAT_AWARE]), [seeds[0], seeds[-1]], 100.0)
    assert [float(rows[0]["rmse_pos"]), float(rows[-1]["rmse_pos"])] == ref.rmse_pos.tolist()


def test_sim_runs_stopped_before_any_run_writes_nothing(jobs: list[Job], tmp_path: Path) -> None:
    # SIGTERM while the workers start: no run finished, nothing written (no empty CSV).
    runs_csv = tmp_path / "runs.csv"
    j = start(jobs, "uuv-sim", "--runs", "200", "--duration", "10", "--params", SAT_AWARE,
              "--runs-csv", str(runs_csv), "--quiet")
    j.wait_until(lambda: len(j.seen) >= 2, "worker processes")
    rc, elapsed = j.stop(signal.SIGTERM, group=False)
    assert rc == 143 and elapsed < STOP_WITHIN and j.alive() == []
    assert j.lines("stderr") == ["uuv-sim: stopped by SIGTERM after 0 of 200 runs; nothing "
                                 "written"]
    assert not runs_csv.exists()


# -- the batch's worker processes ----------------------------------------------------------------

def spawned_workers() -> list[int]:
    """This process's multiprocessing spawn children (the batch's workers)."""
    out = []
    for c in _children(os.getpid()):
        try:
            if b"multiprocessing.spawn" in Path(f"/proc/{c}/cmdline").read_bytes():
                out.append(c)
        except OSError:
            pass
    return out


def test_a_lost_worker_fails_the_batch_and_leaves_no_process() -> None:
    # A worker killed from outside (kill -9, the OOM killer): the batch raises at once instead
    # of waiting for that worker's task forever, and the other worker is killed with it.
    seen: list[int] = []

    def progress(done: int) -> None:
        if not seen:
            seen.extend(spawned_workers())
            os.kill(seen[0], signal.SIGKILL)

    # 256 runs of 100 s: enough for 2 workers (>= 64 runs each), tasks of about a second
    with pytest.raises(RuntimeError, match=r"ended unexpectedly \(exit code -9\)"):
        simulate_batch_parallel(load_parm_files([SAT_AWARE]), list(range(256)), 100.0,
                                workers=2, progress=progress)
    assert len(seen) == 2 and all(_stat(pid) is None for pid in seen)  # both reaped
    assert spawned_workers() == []


def test_a_failing_task_raises_the_workers_exception() -> None:
    # An exception in a worker is raised in the parent as it is raised in-process (type and
    # message), with the worker's traceback as a note; no worker is left.
    params = load_parm_files([SAT_AWARE])
    with pytest.raises(ValueError) as here:
        simulate_batch(params, [1], 1.0, scenario="nope")
    with pytest.raises(ValueError) as there:
        # (128 runs: enough for 2 workers, >= 64 runs each)
        simulate_batch_parallel(params, list(range(128)), 1.0, scenario="nope", workers=2)
    assert str(there.value) == str(here.value) == ("unknown trajectory 'nope' (known: "
                                                  "paper-helix, hold)")
    assert "in a worker process" in there.value.__notes__[0]
    assert spawned_workers() == []


# -- uuv-campaign -------------------------------------------------------------------------------

def campaign_file(tmp_path: Path, duration: float) -> Path:
    # 12 cases x 4 seeds of the adaptive ANTSMC with K1 freezing: Python single runs (a
    # worker pool per case locally, one case per Dask worker task)
    f = tmp_path / "c.toml"
    f.write_text(f"duration = {duration}\n[seeds]\nfirst = 5\ncount = 4\n[grid]\n"
                 "ASMC_ADAPT = [1]\nCUR_KAPPA = [" + ", ".join(f"{0.1 * k:.1f}" for k in
                                                           range(1, 13)) + "]\n")
    return f


def stored(runs_csv: Path) -> dict[str, list[int]]:
    """Seeds per case in a runs.csv (empty when there is none)."""
    if not runs_csv.exists():
        return {}
    by_case: dict[str, list[int]] = {}
    with open(runs_csv, newline="") as fh:
        for r in csv.DictReader(fh):
            by_case.setdefault(r["case"], []).append(int(r["seed"]))
    return by_case


def some_case_stored(runs_csv: Path) -> bool:
    """A complete case is in runs.csv (polled while the campaign may be appending)."""
    try:
        return len(stored(runs_csv)) >= 1
    except (KeyError, ValueError):  # a header or a row half-written at this instant
        return False


def check_stopped_campaign(j: Job, sig: int, runs_csv: Path) -> None:
    rc, elapsed = j.stop(sig, group=sig == signal.SIGINT)
    assert rc == exit_code(sig), j.text("stderr")
    assert elapsed < STOP_WITHIN and j.alive() == [], (elapsed, j.alive())
    no_traceback(j)
    # stdout: the opening line only (no summary); stderr: the bar, then the one line
    assert j.lines("stdout") == ["uuv-campaign: 12 cases x 4 seeds; 0 already finished, "
                                 "12 to run"]
    err = [s for s in j.lines("stderr") if not s.startswith("cases:")]
    assert len(err) == 1, err
    m = re.fullmatch(rf"uuv-campaign: stopped by {signal.Signals(sig).name} after (\d+) of 12 "
                     rf"cases \((\d+) runs\); {re.escape(str(runs_csv))} has (\d+) complete "
                     r"cases \((\d+) runs\), run again to resume", err[0])
    assert m, err[0]
    ran, ran_runs, kept, kept_runs = map(int, m.groups())
    by_case = stored(runs_csv)
    assert ran == kept == len(by_case) >= 1  # a fresh campaign: all its cases are this run's
    assert ran_runs == kept_runs == 4 * kept == sum(map(len, by_case.values()))
    assert all(sorted(s) == [5, 6, 7, 8] for s in by_case.values())  # each case complete
    assert all(json.loads(k)["ASMC_ADAPT"] == 1.0 for k in by_case)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_campaign_stop_keeps_complete_cases(jobs: list[Job], tmp_path: Path, sig: int) -> None:
    # 4 seeds of 60 s on 2 workers: about 1.5 s a case. Stopped once a case is in runs.csv
    # (SIGTERM to the parent, SIGINT to the group as a terminal's Ctrl-C); then started again
    # with --max-cases 0 it sees those cases as finished (resumable).
    f = campaign_file(tmp_path, 60.0)
    out = tmp_path / "out"
    j = start(jobs, "uuv-campaign", str(f), "--out", str(out))
    j.wait_until(lambda: some_case_stored(out / "runs.csv"), "a complete case")
    check_stopped_campaign(j, sig, out / "runs.csv")
    kept = len(stored(out / "runs.csv"))
    again = subprocess.run([str(BIN / "uuv-campaign"), str(f), "--out", str(out),
                            "--max-cases", "0"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 0, again.stderr
    assert f"{kept} already finished, {12 - kept} to run" in again.stdout


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_campaign_on_local_dask_stops(jobs: list[Job], tmp_path: Path, sig: int) -> None:
    # The same campaign on a two-worker LocalCluster (nanny and worker processes): a worker
    # busy in a case is killed, the client and the cluster closed, within the 2 s.
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    j = start(jobs, "uuv-campaign", str(campaign_file(tmp_path, 60.0)), "--out", str(out),
              "--dask", "local")
    j.wait_until(lambda: some_case_stored(out / "runs.csv"), "a complete case", timeout=60)
    assert len(j.seen) >= 2  # the Dask worker processes
    check_stopped_campaign(j, sig, out / "runs.csv")


def test_a_dask_stop_silences_the_loggers_dask_configures_apart() -> None:
    # Dask's configuration gives distributed.client a level of its own (WARNING), so setting
    # "distributed" alone left its "Couldn't gather 1 keys, rescheduling" (a worker killed with
    # a result on its way) as a second stderr line after a stop: once in CI
    # (test_campaign_on_local_dask_stops[SIGINT]).
    pytest.importorskip("distributed")
    names = ["distributed", *(n for n in logging.root.manager.loggerDict
                              if n.startswith("distributed."))]
    levels = {n: logging.getLogger(n).level for n in names}
    assert levels["distributed.client"] == logging.WARNING  # why the parent is not enough
    try:
        campaign_cli._stop_dask(None, None, local=False)
        assert [n for n in names if logging.getLogger(n).isEnabledFor(logging.ERROR)] == []
    finally:
        for n, level in levels.items():
            logging.getLogger(n).setLevel(level)


# -- start-up of the stack, the SITL and the autopilot --------------------------------------------

READY = {"uuv-sitl": "uuv-sitl: 1x real time", "uuv-autopilot": "uuv-autopilot: node 10"}
LAST = {"uuv-sitl": "uuv-sitl: simulated", "uuv-autopilot": "uuv-autopilot: stopped after"}


def sigterm_caught(pid: int) -> bool:
    """Whether the process handles SIGTERM itself (its Python handler is installed: main runs)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        pass
    return False


def check_start_up_stop(j: Job, sig: int, state: Path) -> str:
    """The outcome of a stop signal to a SITL or autopilot that may still be starting; which
    one it is follows from the output: killed before Python's handlers were in place (no
    output; the shell reports 128 + signal as for an exit code), stopped in its start-up (one
    line, 128 + signal) or, when the ready line is out, the normal clean stop (exit 0)."""
    rc, elapsed = j.stop(sig, group=False)
    assert elapsed < STOP_WITHIN and j.alive() == []
    no_traceback(j)
    lines = j.lines("stdout") + j.lines("stderr")
    if any(READY[j.name] in s for s in lines):
        assert rc == 0 and any(LAST[j.name] in s for s in lines), lines
        outcome = "after ready"
    elif not lines:
        assert rc == -sig, rc
        outcome = "killed while importing"
    else:
        assert rc == exit_code(sig), (rc, lines)
        assert lines == [f"{j.name}: stopped by {signal.Signals(sig).name} during start-up"]
        outcome = "stopped in start-up"
    # the autopilot's run marker is cleared (or never written): no false "unclean stop" next
    assert not (state / "uuv-autopilot" / "run-state").exists()
    return outcome


@pytest.mark.parametrize("delay", [0.05, 0.15, 0.3])
@pytest.mark.parametrize("name", ["uuv-sitl", "uuv-autopilot"])
def test_sigterm_during_start_up(jobs: list[Job], tmp_path: Path, name: str,
                                 delay: float) -> None:
    j = start(jobs, name, "--can-channel", CHANNEL)
    time.sleep(delay)
    check_start_up_stop(j, signal.SIGTERM, tmp_path / "state")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("name", ["uuv-sitl", "uuv-autopilot"])
def test_stop_signal_once_main_runs(jobs: list[Job], tmp_path: Path, name: str,
                                    sig: int) -> None:
    # The signal as soon as the process handles SIGTERM itself (its main is running: parsing,
    # opening the bus): one line and 128 + signal, or the normal stop if it got ready first.
    j = start(jobs, name, "--can-channel", CHANNEL)
    j.wait_until(lambda: sigterm_caught(j.p.pid), "SIGTERM handler installed")
    outcome = check_start_up_stop(j, sig, tmp_path / "state")
    assert outcome != "killed while importing"


@pytest.mark.parametrize(("when", "sig", "group"), [
    ("stack handler", signal.SIGTERM, False), ("children starting", signal.SIGTERM, False),
    ("children starting", signal.SIGINT, True), ("0.3 s", signal.SIGTERM, False)],
    ids=["handler-SIGTERM", "children-SIGTERM", "children-SIGINT-group", "0.3s-SIGTERM"])
def test_stack_stopped_while_starting(jobs: list[Job], when: str, sig: int, group: bool) -> None:
    # uuv-stack starts uuv-autopilot and uuv-sitl. A stop once its own handler is in (it may
    # not have started them), once a child exists (they are importing; SIGINT to the group is
    # a terminal's Ctrl-C, which reaches the stack only: the children have their own group),
    # or after 0.3 s: exit 0 as for any stop of the stack, no child left, no traceback.
    j = start(jobs, "uuv-stack", "--can-channel", CHANNEL)
    if when == "stack handler":
        j.wait_until(lambda: sigterm_caught(j.p.pid), "SIGTERM handler installed")
    elif when == "children starting":
        j.wait_until(lambda: len(j.seen) >= 1, "a child process")
    else:
        time.sleep(0.3)
    rc, elapsed = j.stop(sig, group)
    assert rc in (0, -signal.SIGTERM), j.text("stdout")  # -15: still importing (no children)
    assert rc == 0 or not j.seen
    assert elapsed < STOP_WITHIN and j.alive() == []
    no_traceback(j)
    for line in j.lines("stdout"):  # what the children said: their start-up stop or normal stop
        assert re.match(r"\[(sitl|autopilot)\] uuv-(sitl|autopilot): ", line), line


# -- the stop-signal modes of autopilot/cli_common.py (in this process) ----------------------------

@pytest.fixture
def stop_state() -> Iterator[None]:
    """A fresh stop state, and this process's own SIGINT/SIGTERM handlers back afterwards."""
    before = {s: signal.getsignal(s) for s in cli_common.STOP_SIGNALS}
    cli_common._STOP = cli_common._StopState()
    yield
    for s, h in before.items():
        signal.signal(s, h)
    cli_common._STOP = cli_common._StopState()


def test_stop_signal_modes(stop_state: None) -> None:
    # raise mode: the signal is an exception with the shell's exit code
    raise_on_stop_signals()
    with pytest.raises(Stopped) as stop:
        signal.raise_signal(signal.SIGTERM)
    assert (stop.value.name, stop.value.exit_code) == ("SIGTERM", 143)
    # while a Stopped is being handled, another signal does not interrupt the clean-up
    try:
        raise Stopped(signal.SIGINT)
    except Stopped:
        signal.raise_signal(signal.SIGTERM)  # ignored
    # a held block finishes; the signal is raised when it ends (a process that caught a
    # Stopped ends: the state starts afresh here, as in a new process)
    cli_common._STOP = cli_common._StopState()
    raise_on_stop_signals()
    done = []
    with pytest.raises(Stopped) as stop:
        with stop_signals_held():
            signal.raise_signal(signal.SIGINT)
            done.append("rest of the block")
    assert done == ["rest of the block"] and stop.value.exit_code == 130
    # hold, then the loop's handler: called once, at once, for the held signal
    cli_common._STOP = cli_common._StopState()
    hold_stop_signals()
    signal.raise_signal(signal.SIGTERM)
    signal.raise_signal(signal.SIGTERM)
    calls: list[int] = []
    on_stop_signals(lambda: calls.append(1))
    assert calls == [1]
    signal.raise_signal(signal.SIGINT)  # flag mode: every signal calls it
    assert calls == [1, 1]


def test_a_swallowed_stop_reaches_the_loop(stop_state: None) -> None:
    # Code that swallows BaseException (an extension module's import did) loses the Stopped;
    # the loop's handler still gets the stop when it is installed, and raise mode raises it
    # again at its next checkpoint.
    raise_on_stop_signals()
    try:
        signal.raise_signal(signal.SIGTERM)
    except BaseException:  # noqa: B036 - the swallowing this test is about
        pass
    with pytest.raises(Stopped):
        raise_on_stop_signals()
    try:
        signal.raise_signal(signal.SIGINT)
    except BaseException:  # noqa: B036
        pass
    calls: list[int] = []
    on_stop_signals(lambda: calls.append(1))
    assert calls == [1]
