"""Monte Carlo: many in-process runs (one current seed each), spread over worker processes.

A batch is a loop over seeds of the compiled run ``sitl.kernel.run``, the same function
``simulate`` calls (control step, plant, current, metrics), so a run of a batch is the single
run of that seed, bit for bit, whatever the configuration (tests/test_numerics.py). Metrics are
accumulated on the fly (``sitl.metrics``), so memory stays at a few arrays per run plus the
pre-drawn current noise. ``simulate_batch_parallel`` splits the seeds over processes (here),
``tools/campaign_cli.py`` over a Dask cluster.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess

import numpy as np
from numpy.typing import NDArray

from autopilot.vehicle.param_registry import ParamSet
from sitl import kernel

Arr = NDArray[np.float64]
N_ROW = kernel.N_METRICS  # the metric vector of sitl.metrics (METRICS)


@dataclass(frozen=True)
class BatchResult:
    seeds: NDArray[np.int64]
    rmse_pos: Arr
    max_pos_err: Arr
    max_att_err: Arr  # (N, 3)
    reach_time: Arr
    sat_fraction: Arr
    chattering: Arr
    mean_sq_thrust: Arr
    peak_disturbance: Arr  # (N, 6)
    exceeded_authority: NDArray[np.bool_]  # the current's drag beat the thrusters on an axis
    final_eta: Arr  # (N, 6)


def current_noise(seeds: Sequence[int], n: int, sigma: float) -> Arr:
    """w_k for every run: the same draws as CurrentSource (default_rng(seed), one per step)."""
    return np.stack([sigma * np.random.default_rng(s).standard_normal(n) for s in seeds])


def result_from_rows(seeds: Sequence[int], M: Arr) -> BatchResult:
    """A BatchResult from rows in the metric order of sitl.metrics (METRICS)."""
    return BatchResult(seeds=np.asarray(seeds), rmse_pos=M[:, 0], max_pos_err=M[:, 1],
                       max_att_err=M[:, 2:5], reach_time=M[:, 5], sat_fraction=M[:, 6],
                       chattering=M[:, 7], mean_sq_thrust=M[:, 8], peak_disturbance=M[:, 9:15],
                       exceeded_authority=M[:, 15] > 0.5, final_eta=M[:, 16:22])


def simulate_batch(params: ParamSet, seeds: Sequence[int], duration: float,
                   scenario: str = "paper-helix",
                   progress: Callable[[int], None] | None = None,
                   controller: str = "antsmc") -> BatchResult:
    """The runs of ``seeds`` one after the other in this process; a run that diverges gets NaN
    metrics. ``progress`` receives the last step done (summed as a share of the seeds)."""
    n = int(round(duration / params["SIM_DT"]))
    r = kernel.prepare(params, controller, scenario, n)
    rows = np.empty((len(seeds), N_ROW))
    for j, seed in enumerate(seeds):
        done, m, _ = kernel.run_one(r, int(seed))
        rows[j] = m if done == n else np.nan
        if progress is not None:
            progress((j + 1) * n // len(seeds) - 1)
    return result_from_rows(seeds, rows)


def concat(parts: Sequence[BatchResult]) -> BatchResult:
    """One BatchResult of several, runs in the order given."""
    return BatchResult(**{f: np.concatenate([getattr(p, f) for p in parts])
                          for f in BatchResult.__dataclass_fields__})


# Worker processes. Each serves tasks over its own pipe: a task (parameters, seeds, duration,
# scenario, controller) in, ("steps", k) progress messages and then ("done", BatchResult) or
# ("failed", exception) out. The parent hands a task to whichever worker is free and kills the
# workers when the batch ends, is stopped or fails: nothing of them outlives the batch.
Task = tuple[dict[str, float], list[int], float, str, str]

PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel kills this worker when its parent dies, even by SIGKILL; a parent
    already gone (before the prctl) ends it now."""
    import ctypes
    import os
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the pipe's end still stops an idle worker
        pass
    if os.getppid() != parent:
        os._exit(1)


def _serve(conn: Connection, parent: int) -> None:
    """A worker process's main. SIGINT is the parent's to handle (a terminal's Ctrl-C reaches
    the whole process group): ignored here, as it already is blocked since the spawn."""
    import pickle
    import signal
    import traceback

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        try:
            reply: tuple[str, object] = ("done", _run_task(conn, task))
        except Exception as exc:  # the parent raises it, with the worker's traceback
            text = traceback.format_exc()
            try:
                pickle.dumps(exc)
            except Exception:
                exc = RuntimeError(f"{type(exc).__name__}: {exc}")
            exc.add_note("in a worker process:\n" + text)
            reply = ("failed", exc)
        try:
            conn.send(reply)
        except OSError:
            return


def _run_task(conn: Connection, task: Task) -> BatchResult:
    overrides, seeds, duration, scenario, controller = task
    params = ParamSet(overrides)
    n = int(round(duration / params["SIM_DT"]))
    reported = [0]

    def tick(k: int) -> None:  # k: the last step done; sent in chunks of >= 100 steps
        step = k + 1 - reported[0]
        if step >= 100:
            conn.send(("steps", step))
            reported[0] = k + 1

    result = simulate_batch(params, seeds, duration, scenario, progress=tick,
                            controller=controller)
    if n > reported[0]:
        conn.send(("steps", n - reported[0]))  # every task counts n steps in the end
    return result


def _task_size(n_seeds: int, workers: int) -> int:
    """Seeds per task: small enough that results arrive as they complete and a stop loses
    little (a task of 128 runs of 100 s takes about a second), large enough that the cost of a
    task (some milliseconds) does not count; equal tasks of at most 128."""
    share = math.ceil(n_seeds / workers)
    return math.ceil(share / math.ceil(share / 128))


def simulate_batch_parallel(params: ParamSet, seeds: Sequence[int], duration: float,
                            scenario: str = "paper-helix", workers: int = 0,
                            progress: Callable[[int], None] | None = None,
                            controller: str = "antsmc",
                            finished: Callable[[BatchResult], None] | None = None
                            ) -> BatchResult:
    """simulate_batch split over processes (runs are independent: identical results).

    ``workers`` 0 = one per CPU core, used only when there are enough runs to pay for the
    processes (>= 64 per worker: a run takes milliseconds). ``progress`` receives the
    number of steps done, summed over the workers; ``finished`` each group of runs as it
    completes (what a caller keeps when the batch is stopped). An exception in the parent while
    the workers run (a stop signal, a failed task) kills them before it propagates.
    """
    import os

    n_cpu = os.cpu_count() or 1
    workers = workers or n_cpu
    workers = max(1, min(workers, len(seeds) // 64 or 1))
    if workers == 1:
        whole = simulate_batch(params, seeds, duration, scenario,
                               progress=None if progress is None else lambda k: progress(k + 1),
                               controller=controller)
        if finished is not None:
            finished(whole)
        return whole
    size = _task_size(len(seeds), workers)
    overrides = dict(params)
    tasks: list[Task] = [(overrides, [int(s) for s in seeds[i:i + size]], duration, scenario,
                          controller) for i in range(0, len(seeds), size)]
    parts: list[BatchResult | None] = [None] * len(tasks)
    procs: list[BaseProcess] = []
    conns: list[Connection] = []
    try:
        _start_workers(workers, procs, conns)
        todo = iter(range(len(tasks)))
        busy: dict[Connection, int] = {}

        def lost(conn: Connection) -> RuntimeError:
            p = procs[conns.index(conn)]
            p.join(1.0)
            return RuntimeError(f"a worker process of the batch ended unexpectedly (exit code "
                                f"{p.exitcode})")

        def give(conn: Connection) -> None:
            i = next(todo, None)
            if i is not None:
                try:
                    conn.send(tasks[i])
                except OSError:
                    raise lost(conn) from None
                busy[conn] = i

        for conn in conns:
            give(conn)
        steps = 0
        while busy:
            for ready in wait(list(busy), timeout=0.2):
                assert isinstance(ready, Connection)
                try:
                    kind, value = ready.recv()
                except (EOFError, OSError):
                    raise lost(ready) from None
                if kind == "steps":
                    steps += value
                    continue
                if kind == "failed":
                    raise value
                i = busy.pop(ready)
                parts[i] = value
                if finished is not None:
                    finished(value)
                give(ready)
            if progress is not None:
                progress(steps // len(tasks))
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.join()
        for conn in conns:
            conn.close()
    return concat([p for p in parts if p is not None])


def _start_workers(n: int, procs: list[BaseProcess], conns: list[Connection]) -> None:
    """n spawned worker processes and the parent's ends of their pipes, appended as they start.
    They start with SIGINT blocked (the signal mask is inherited; Python does not unblock it):
    a Ctrl-C during their start-up cannot make them print a traceback."""
    import multiprocessing as mp
    import os
    import signal
    from multiprocessing import resource_tracker

    ctx = mp.get_context("spawn")
    resource_tracker.ensure_running()  # first: starting it unblocks SIGINT again
    with _stop_signals_deferred():
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            for _ in range(n):
                here, there = ctx.Pipe()
                worker = ctx.Process(target=_serve, args=(there, os.getpid()), daemon=True)
                worker.start()
                there.close()
                procs.append(worker)
                conns.append(here)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextmanager
def _stop_signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait for the end of the block, then go to the handlers there were
    (a stop raised half-way through a spawn would leave a child that is not killed, and which
    prints a traceback when its start-up data never comes). Main thread only, as handlers."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    before = {s: signal.signal(s, lambda signum, frame: caught.append(signum))
              for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        if caught:
            signal.raise_signal(caught[0])
