"""The in-process run, compiled: control step, plant, water current and metrics in one loop.

``run`` is a loop over the functions every other path calls: the control step
(``autopilot.core.control.control_step``, as the autopilot's ``ControlLoop``), the plant
(``autopilot.core.dynamics.plant_step``, as ``uuv-sitl``'s ``PlantRunner``), the current of
eqs. (16)-(18) with the noise of ``sitl.current_source`` and the metric accumulator of
``sitl.metrics``. With numba it is machine code (``autopilot.core.jit``), so a run costs
microseconds per step, whatever the configuration: ANTSMC as printed or saturation-aware,
PID, any allocation, Euler or RK4, the current-aware heading. Without numba it is the same
Python, slower.

Arguments are a few float64 arrays: ``Run`` holds them (``prepare``), ``run_one`` runs one seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.core import control
from autopilot.core import currents as cur
from autopilot.core import dynamics as dyn
from autopilot.core.allocation import thrust_authority, wrench
from autopilot.core.antsmc import gains_matrix
from autopilot.core.currents import CurrentModel
from autopilot.core.jit import njit, njit_loop
from autopilot.core.model import Vec
from autopilot.core.reference import helix, hold_pose, trajectory
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl import metrics as mt

Arr = Vec  # float64 arrays (the compiled functions take float64 only)
SCENARIOS = {"paper-helix": 0, "hold": 1}
N_METRICS = mt.N_METRICS

# the run vector: time, scenario, plant integrator, current, metric settings
DT, N_STEPS, SCENARIO, INTEGRATOR = range(4)
CURRENT = 4  # CurrentModel code
KAPPA, CUR_MU = 5, 6
DIRECTION = 7  # cos alpha_c, cos beta_c, sin beta_c, sin alpha_c of eq. (18)
AUTHORITY = 11  # thrust authority per axis, 6
T_SETTLE, S_BAND = 17, 18
N_RUN = 19

# logged quantities, (N_LOG, n, 6): log[L_ETA] is the (n, 6) eta log
L_ETA, L_NU, L_ETA_D, L_THRUST, L_SAT, L_K1, L_S, L_VC = range(8)
N_LOG = 8


@njit
def run(P: Arr, G: Arr, B: Arr, Binv: Arr, V: Arr, w: Arr, eta0: Arr, nu0: Arr, log: Arr,
        metrics: Arr) -> int:
    """One run of V[N_STEPS] steps from (eta0, nu0) with the current noise w; rows into
    ``log`` if it has them (else pass an array of 0 rows), the metric vector into
    ``metrics``. Returns the number of steps done (fewer: the state became non-finite)."""
    n = int(V[N_STEPS])
    X = np.empty(control.N_X)
    control.init_state(P, G, X)
    T, sat, tau = np.empty(6), np.empty(6), np.empty(6)
    ref = np.zeros((3, 6))
    override = np.full(6, math.nan)
    eta, nu = eta0.copy(), nu0.copy()
    eta_next, nu_next = np.empty(6), np.empty(6)
    vc, gamma = np.zeros(3), np.empty(6)
    acc = np.empty(mt.N_ACC)
    mt.init_accumulator(acc)
    done = _steps(P, G, B, Binv, V, w, eta0, log, X, T, sat, tau, ref, override, eta, nu,
                  eta_next, nu_next, vc, gamma, acc)
    if done < n:
        return done
    mt.finish(acc, n, metrics)
    for i in range(6):
        metrics[mt.FINAL_ETA + i] = eta[i]
    return n


@njit_loop
def _steps(P: Arr, G: Arr, B: Arr, Binv: Arr, V: Arr, w: Arr, eta0: Arr, log: Arr, X: Arr,
           T: Arr, sat: Arr, tau: Arr, ref: Arr, override: Arr, eta: Arr, nu: Arr,
           eta_next: Arr, nu_next: Arr, vc: Arr, gamma: Arr, acc: Arr) -> int:
    """The loop of ``run`` over the arrays it made (no allocation here, so no reference
    counting: ``jit.njit_loop``); returns the number of steps done."""
    n, dt = int(V[N_STEPS]), V[DT]
    integrator, scenario = int(V[INTEGRATOR]), int(V[SCENARIO])
    keep = log.shape[1] >= n
    authority = dyn.take6(V, AUTHORITY)
    U = 0.0  # U_c of eq. (16), U_c(0) = 0
    for k in range(n):
        t = k * dt
        if scenario == 0:  # eq. (29) with ERRATA 11
            helix(t, ref)
        else:  # hold the initial pose
            hold_pose(eta0, ref)
        tr = dyn.trig(eta)  # for the control step and the plant: the same state eta
        control.control_step_trig(P, G, B, Binv, X, tr, eta, nu, ref, t, True, override, T, sat,
                                  tau)
        any_sat = X[control.SATURATED] != 0.0
        # current over this step: V_c = U_c + kappa (or kappa, or 0), eqs. (17)-(18)
        code = V[CURRENT]
        vc[0], vc[1], vc[2] = cur.ned(cur.speed(code, V[KAPPA], U), V[DIRECTION],
                                      V[DIRECTION + 1], V[DIRECTION + 2], V[DIRECTION + 3])
        if keep:
            for i in range(6):
                log[L_ETA, k, i], log[L_NU, k, i], log[L_ETA_D, k, i] = eta[i], nu[i], ref[0, i]
                log[L_THRUST, k, i], log[L_SAT, k, i] = T[i], sat[i]
                log[L_K1, k, i] = X[control.K1_K + i]
                log[L_S, k, i] = X[control.S + i]
            for i in range(3):
                log[L_VC, k, i] = vc[i]
        dyn.disturbance(P, tr, vc, gamma)
        mt.accumulate(acc, k, t, eta, dyn.row6(ref, 0), T, any_sat,
                      dyn.take6(X, control.S), gamma, authority, V[T_SETTLE], V[S_BAND])
        dyn.plant_step(P, integrator, tr, eta, nu, wrench(B, T), vc, dt, eta_next, nu_next)
        if code == 2.0:
            U = cur.gauss_markov_step(U, w[k], V[CUR_MU], dt)  # eq. (16), ERRATA 8
        ok = True
        for i in range(6):
            if not (math.isfinite(eta_next[i]) and math.isfinite(nu_next[i])):
                ok = False
            eta[i], nu[i] = eta_next[i], nu_next[i]
        if not ok:
            return k + 1
    return n


@dataclass(frozen=True)
class Run:
    """The arrays of ``run`` for one configuration (every seed of a campaign shares them)."""

    P: Arr
    G: Arr
    B: Arr
    Binv: Arr
    V: Arr
    sigma: float  # of the current noise w_k (0: no Gauss-Markov current)
    n: int


def prepare(params: ParamSet, controller: str, scenario: str, n: int) -> Run:
    """The run's arrays from the parameters (``config`` builds the control step's)."""
    trajectory(scenario, np.zeros(6))  # an unknown name raises there, as for ControlLoop
    geom = config.thruster_geometry(params)
    c = config.current_params(params)
    V = np.zeros(N_RUN)
    V[DT], V[N_STEPS], V[SCENARIO] = params["SIM_DT"], n, SCENARIOS[scenario]
    V[INTEGRATOR] = int(params["SIM_INTEG"])
    V[CURRENT], V[KAPPA], V[CUR_MU] = int(c.model), c.kappa, c.mu
    V[DIRECTION:DIRECTION + 4] = (math.cos(c.alpha_c), math.cos(c.beta_c), math.sin(c.beta_c),
                                  math.sin(c.alpha_c))
    V[AUTHORITY:AUTHORITY + 6] = thrust_authority(geom)
    V[T_SETTLE], V[S_BAND] = mt.T_SETTLE, mt.S_BAND
    sigma = c.sigma if c.model == CurrentModel.GAUSS_MARKOV else 0.0
    return Run(config.control_vector(params, controller),
               gains_matrix(config.antsmc_gains(params)), geom.B, geom.B_inv, V, sigma, n)


def noise(r: Run, seed: int) -> Arr:
    """w_k of the run: the draws of sitl.current_source.CurrentSource (default_rng(seed))."""
    if r.sigma == 0.0:
        return np.zeros(r.n)
    return r.sigma * np.random.default_rng(seed).standard_normal(r.n)


def run_one(r: Run, seed: int, eta0: Arr | None = None, nu0: Arr | None = None,
            log: bool = False) -> tuple[int, Arr, Arr]:
    """(steps done, metric vector, log (N_LOG, n, 6) or of 0 rows) of one run."""
    L = np.zeros((N_LOG, r.n if log else 0, 6))
    out = np.zeros(N_METRICS)
    e0 = np.zeros(6) if eta0 is None else np.ascontiguousarray(eta0, dtype=float)
    n0 = np.zeros(6) if nu0 is None else np.ascontiguousarray(nu0, dtype=float)
    done = run(r.P, r.G, r.B, r.Binv, r.V, noise(r, seed), e0, n0, L, out)
    return int(done), out, L


def warm_up() -> None:
    """Load (or compile) ``run`` and what it calls, outside anything timed."""
    run_one(prepare(ParamSet(), "antsmc", "paper-helix", 2), 0, log=True)
