"""Vectorised Monte Carlo: many in-process runs (one current seed each) advanced together.

Every state component is an array over the runs; the equations are the ones of
``autopilot/core/scalar.py`` evaluated with ``ops=ARRAY``, so a batch run is the same
computation as ``simulate`` (ANTSMC, forward Euler or the paper scenario's settings) up to
floating-point rounding of numpy's elementwise functions (tests: pose within 1e-9 relative).
Metrics are accumulated on the fly (the definitions of ``sitl.metrics``), so memory stays at a
few arrays per run plus the pre-drawn current noise. What neither this batch nor the compiled
kernel implements (PID, RK4, the saturation-aware options) runs seed by seed on the Python
paths of ``simulate``, with the same metrics and outputs (``vectorised`` says which).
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

from autopilot.core import scalar
from autopilot.core.allocation import thrust_authority
from autopilot.core.currents import CurrentModel
from autopilot.core.reference import trajectory
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import S_BAND, T_SETTLE

Arr = NDArray[np.float64]
# rmse, max, att x3, reach, sat, chatter, T^2, peak x6, exceeded, final eta x6 (as the kernel)
N_ROW = 1 + 1 + 3 + 1 + 1 + 1 + 1 + 6 + 1 + 6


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


def vectorised(params: ParamSet, controller: str) -> bool:
    """Whether the vectorised batch (and the compiled kernel) implement this configuration:
    the printed ANTSMC with the paper's mixer and forward Euler. Anything else (PID, RK4, the
    saturation-aware options) runs as Python single runs, one per seed."""
    return (controller == "antsmc" and params["SIM_INTEG"] == 0
            and all(params[n] == 0 for n in ("THR_ALLOC", "ASMC_ADAPT", "ASMC_DOB_W")))


def _batch_single_runs(params: ParamSet, seeds: Sequence[int], duration: float, scenario: str,
                       controller: str, progress: Callable[[int], None] | None) -> BatchResult:
    """``simulate`` seed by seed, with the metrics of ``sitl.metrics`` (the definitions the
    vectorised batch accumulates on the fly); a run that diverges gets NaN metrics."""
    from sitl.metrics import compute_metrics, disturbance_history
    from sitl.simulation import SimulationDiverged, simulate_python

    model = config.vehicle_model(params)
    authority = thrust_authority(config.thruster_geometry(params))
    n = int(round(duration / params["SIM_DT"]))
    rows = []
    for j, seed in enumerate(seeds):
        p = params.copy()
        p.set("SIM_SEED", int(seed))
        try:
            r, plant = simulate_python(p, duration, controller, scenario)
        except SimulationDiverged:
            rows.append([np.nan] * N_ROW)
        else:
            m = compute_metrics(model, r.t, r.eta, r.eta_d, r.thrust, r.saturated, r.s,
                                r.vc_ned)
            gamma = disturbance_history(model, r.eta, r.vc_ned)
            exceeded = bool(np.any(np.abs(gamma) > authority))
            rows.append([m.rmse_pos, m.max_pos_err, *m.max_att_err, m.reach_time,
                         m.sat_fraction, m.chattering, m.mean_sq_thrust, *m.peak_disturbance,
                         float(exceeded), *plant.eta.tolist()])
        if progress is not None:
            progress((j + 1) * n // len(seeds) - 1)
    return _result(seeds, np.array(rows, dtype=float).reshape(len(seeds), N_ROW))


def _batch_compiled(params: ParamSet, seeds: Sequence[int], duration: float, scenario: str,
                    progress: Callable[[int], None] | None) -> BatchResult:
    """The compiled kernel run by run (the same metrics; runs are independent)."""
    from sitl import kernel

    n = int(round(duration / params["SIM_DT"]))
    consts = kernel.constants(params)
    rows = []
    for j, seed in enumerate(seeds):
        done, m, _ = kernel.run_one(params, n, scenario, int(seed), np.zeros(6), np.zeros(6),
                                    log=False, consts=consts)
        if done < n:
            m = np.full(kernel.N_METRICS, np.nan)
        rows.append(m)
        if progress is not None:
            progress((j + 1) * n // len(seeds) - 1)
    return _result(seeds, np.array(rows).reshape(len(seeds), kernel.N_METRICS))


def _result(seeds: Sequence[int], M: Arr) -> BatchResult:
    """A BatchResult from rows in the kernel's metric order (sitl/kernel.py N_METRICS)."""
    return BatchResult(seeds=np.asarray(seeds), rmse_pos=M[:, 0], max_pos_err=M[:, 1],
                       max_att_err=M[:, 2:5], reach_time=M[:, 5], sat_fraction=M[:, 6],
                       chattering=M[:, 7], mean_sq_thrust=M[:, 8], peak_disturbance=M[:, 9:15],
                       exceeded_authority=M[:, 15] > 0.5, final_eta=M[:, 16:22])


def simulate_batch(params: ParamSet, seeds: Sequence[int], duration: float,
                   scenario: str = "paper-helix",
                   progress: Callable[[int], None] | None = None,
                   compiled: bool = True, controller: str = "antsmc") -> BatchResult:
    """All runs together; ``compiled`` (default): the compiled kernel run by run when it
    covers the configuration, else the vectorised Python batch below; configurations that
    neither implements (``vectorised``) run one by one on the Python paths."""
    from sitl import kernel

    if not vectorised(params, controller):
        return _batch_single_runs(params, seeds, duration, scenario, controller, progress)
    if compiled and kernel.supported(params, "antsmc", scenario):
        return _batch_compiled(params, seeds, duration, scenario, progress)
    dt = params["SIM_DT"]
    n = int(round(duration / dt))
    N = len(seeds)
    model = config.vehicle_model(params)
    geom = config.thruster_geometry(params)
    gains = config.antsmc_gains(params)
    cur = config.current_params(params)
    sm = scalar.ScalarModel(model)
    A = scalar.ARRAY
    B, Binv, lim = geom.B, geom.B_inv, geom.thrust_max
    col = (6, 1)
    K_min, k_alpha, mu = (np.reshape(x, col) for x in (gains.K_min, gains.k_alpha, gains.mu))
    ref_fn = trajectory(scenario, np.zeros(6))
    eta, nu = np.zeros((6, N)), np.zeros((6, N))
    K1 = np.repeat(np.reshape(gains.K1_0, col), N, axis=1)
    rate: Arr | None = None
    U = np.zeros(N)
    w = current_noise(seeds, n, cur.sigma) if cur.model == CurrentModel.GAUSS_MARKOV else None
    direction = np.array([math.cos(cur.alpha_c) * math.cos(cur.beta_c), math.sin(cur.beta_c),
                          math.sin(cur.alpha_c) * math.cos(cur.beta_c)]).reshape(3, 1)
    authority = thrust_authority(geom).reshape(col)
    Alin = np.reshape(model.added_mass[:3], (3, 1))
    L3, Q3 = np.reshape(model.lin_damping[:3], (3, 1)), np.reshape(model.quad_damping[:3], (3, 1))
    # accumulators
    sq_err = np.zeros(N)
    sq_all, max_all, att_all = np.zeros(N), np.zeros(N), np.zeros((3, N))
    late_n = 0
    max_err = np.zeros(N)
    max_att = np.zeros((3, N))
    reach = np.full(N, np.nan)
    sat_steps = np.zeros(N)
    chatter = np.zeros(N)
    t_sq = np.zeros(N)
    peak = np.zeros((6, N))
    exceeded = np.zeros(N, dtype=bool)
    T_prev: Arr | None = None
    for k in range(n):
        t = k * dt
        ref = ref_fn(t)
        if rate is not None:
            K1 = K1 + dt * rate
        tau_l, s_l = scalar.antsmc_tau(sm, gains, eta, nu, ref.eta, ref.eta_dot, ref.eta_ddot,
                                       K1, A)
        tau, s = np.array(tau_l), np.array(s_l)
        rate = np.where(K1 > K_min, k_alpha * np.sign(np.abs(s) - mu), K_min)
        tau = np.where(np.isfinite(tau).all(axis=0), tau, 0.0)
        T = Binv @ tau
        sat = np.abs(T) > lim
        T = np.clip(T, -lim, lim)
        # current over this step: V_c = U_c + kappa (or kappa, or 0)
        if cur.model == CurrentModel.OFF:
            Vc = np.zeros(N)
        elif cur.model == CurrentModel.CONSTANT:
            Vc = np.full(N, cur.kappa)
        else:
            Vc = U + cur.kappa
        vc = direction * Vc
        # metrics of row k (as sitl.metrics: state at t_k, thrust over the step)
        d2 = ((ref.eta[:3, None] - eta[:3]) ** 2).sum(axis=0)
        att = np.abs(A.wrap(ref.eta[3:, None] - eta[3:]))
        if t >= T_SETTLE - 1e-9:
            sq_err += d2
            late_n += 1
            max_err = np.maximum(max_err, np.sqrt(d2))
            max_att = np.maximum(max_att, att)
        # whole-run figures: used when the run ends before T_SETTLE (as sitl.metrics does)
        sq_all += d2
        max_all = np.maximum(max_all, np.sqrt(d2))
        att_all = np.maximum(att_all, att)
        inside = np.all(np.abs(s) < S_BAND, axis=0) & np.isnan(reach)
        reach[inside] = t
        sat_steps += sat.any(axis=0)
        if T_prev is not None:
            chatter += np.abs(T - T_prev).sum(axis=0)
        T_prev = T
        t_sq += (T * T).sum(axis=0)
        gamma = _disturbance(eta, vc, Alin, L3, Q3)
        peak = np.maximum(peak, np.abs(gamma))
        exceeded |= np.any(np.abs(gamma) > authority, axis=0)
        # plant: forward Euler (ERRATA 13)
        e_dot = scalar.eta_dot(eta, nu, A)
        n_dot = scalar.nu_dot(sm, eta, nu, list(B @ T), list(vc), A)
        eta = eta + dt * np.array(e_dot)
        nu = nu + dt * np.array(n_dot)
        if w is not None:
            U = U + dt * (-cur.mu * U + w[:, k])
        if progress is not None:
            progress(k)
    if late_n == 0:
        sq_err, late_n, max_err, max_att = sq_all, n, max_all, att_all
    return BatchResult(
        seeds=np.asarray(seeds), rmse_pos=np.sqrt(sq_err / late_n), max_pos_err=max_err,
        max_att_err=max_att.T, reach_time=reach, sat_fraction=sat_steps / n,
        chattering=chatter / max(n - 1, 1), mean_sq_thrust=t_sq / (6 * n),
        peak_disturbance=peak.T, exceeded_authority=exceeded, final_eta=eta.T)


def _disturbance(eta: Arr, vc_ned: Arr, Alin: Arr, L3: Arr, Q3: Arr) -> Arr:
    """gamma of eq. (20) for an irrotational current: [D(nu_c) v_c; v_c x (A_lin v_c)]."""
    cf, sf, ct, st, cp, sp = (np.cos(eta[3]), np.sin(eta[3]), np.cos(eta[4]), np.sin(eta[4]),
                              np.cos(eta[5]), np.sin(eta[5]))
    R = [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st,
         sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf,
         -st, ct * sf, ct * cf]
    v = np.array([R[0] * vc_ned[0] + R[3] * vc_ned[1] + R[6] * vc_ned[2],
                  R[1] * vc_ned[0] + R[4] * vc_ned[1] + R[7] * vc_ned[2],
                  R[2] * vc_ned[0] + R[5] * vc_ned[1] + R[8] * vc_ned[2]])
    lin = -(L3 + Q3 * np.abs(v)) * v
    a = Alin * v
    rot = np.cross(v, a, axis=0)
    return np.concatenate([lin, rot])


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


def _task_size(params: ParamSet, n_seeds: int, workers: int, scenario: str,
               controller: str) -> int:
    """Seeds per task: small enough that results arrive as they complete and a stop loses
    little. One per Python single run (about a second each); compiled runs (milliseconds
    each) in equal tasks of at most 1024 per worker share (a task costs some 50 ms more); the
    vectorised Python batch is fastest wide, one task per worker."""
    from sitl import kernel

    share = math.ceil(n_seeds / workers)
    if not vectorised(params, controller):
        return 1
    if kernel.supported(params, controller, scenario):
        return math.ceil(share / math.ceil(share / 1024))
    return share


def simulate_batch_parallel(params: ParamSet, seeds: Sequence[int], duration: float,
                            scenario: str = "paper-helix", workers: int = 0,
                            progress: Callable[[int], None] | None = None,
                            controller: str = "antsmc",
                            finished: Callable[[BatchResult], None] | None = None
                            ) -> BatchResult:
    """simulate_batch split over processes (runs are independent: identical results).

    ``workers`` 0 = one per CPU core, used only when there are enough runs to pay for the
    processes (>= 64 per worker for the vectorised and compiled batches, where a run takes
    milliseconds; >= 1 for Python single runs, about a second each). ``progress`` receives the
    number of steps done, summed over the workers; ``finished`` each group of runs as it
    completes (what a caller keeps when the batch is stopped). An exception in the parent while
    the workers run (a stop signal, a failed task) kills them before it propagates.
    """
    import os

    n_cpu = os.cpu_count() or 1
    workers = workers or n_cpu
    per_worker = 64 if vectorised(params, controller) else 1
    workers = max(1, min(workers, len(seeds) // per_worker or 1))
    if workers == 1:
        whole = simulate_batch(params, seeds, duration, scenario,
                               progress=None if progress is None else lambda k: progress(k + 1),
                               controller=controller)
        if finished is not None:
            finished(whole)
        return whole
    size = _task_size(params, len(seeds), workers, scenario, controller)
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
