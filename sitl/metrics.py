"""Run metrics, computed from logged arrays (the same arrays the CSV holds).

Definitions (used by ``uuv-sim``, ``tools.compare`` and the tests):

* ``rmse_pos``: sqrt(mean over t >= t_settle of |p_d - p|^2), p = (x, y, z), m.
* ``max_pos_err``: max over t >= t_settle of |p_d - p|, m.
* ``max_att_err``: per angle (phi, theta, psi), max over t >= t_settle of the wrapped error, rad.
* ``reach_time``: first t at which |s_i| < s_band for every axis at once, s (NaN if never,
  or for controllers without a sliding surface).
* ``sat_fraction``: fraction of steps in which at least one thruster was clipped.
* ``chattering``: mean over steps of sum_i |T_i[k+1] - T_i[k]|, N per step.
* ``mean_sq_thrust``: mean over steps and thrusters of T_i^2, N^2.
* ``peak_disturbance``: per axis, max over the run of |gamma_i|, gamma of eq. (20) from the
  body-frame current (ERRATA 7: reporting only), N and N m.
* ``exceeded_authority`` (campaigns): gamma_i beyond the thrusters' authority on some axis.

One implementation: ``accumulate`` adds one row (step) to an accumulator vector and
``finish`` turns it into the metric vector (order ``METRICS``); the compiled in-process run
(``sitl/kernel.py``) accumulates on the fly, ``compute_metrics`` over logged arrays.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core import dynamics as dyn
from autopilot.core.angles import wrap
from autopilot.core.jit import njit, njit_inline
from autopilot.core.model import Vec, VehicleModel

T_SETTLE = 20.0  # s, the "after t = 20 s"
S_BAND = 0.05  # |s_i| band for the reaching time


@dataclass(frozen=True)
class RunMetrics:
    rmse_pos: float
    max_pos_err: float
    max_att_err: tuple[float, float, float]
    reach_time: float
    sat_fraction: float
    chattering: float
    mean_sq_thrust: float
    peak_disturbance: tuple[float, float, float, float, float, float]

    def as_dict(self) -> dict[str, float]:
        flat: dict[str, float] = {}
        for key, value in asdict(self).items():
            if isinstance(value, tuple):
                names = AXIS3 if len(value) == 3 else AXIS6
                flat.update({f"{key}_{n}": float(v) for n, v in zip(names, value, strict=True)})
            else:
                flat[key] = float(value)
        return flat


AXIS3 = ("phi", "theta", "psi")
AXIS6 = ("x", "y", "z", "phi", "theta", "psi")


# accumulator vector
SQ_ERR, LATE_N, MAX_ERR, SQ_ALL, MAX_ALL = range(5)
MAX_ATT, ATT_ALL = 5, 8  # 3 each
REACH, SAT_STEPS, CHATTER, T_SQ = 11, 12, 13, 14
PEAK = 15  # 6
EXCEEDED = 21
T_PREV = 22  # 6
N_ACC = 28
# metric vector: rmse, max, att x3, reach, sat, chatter, T^2, peak x6, exceeded, final eta x6
METRICS = ("rmse_pos", "max_pos_err", "max_att_err_phi", "max_att_err_theta",
           "max_att_err_psi", "reach_time", "sat_fraction", "chattering", "mean_sq_thrust",
           *(f"peak_disturbance_{a}" for a in ("x", "y", "z", "phi", "theta", "psi")),
           "exceeded_authority", *(f"final_{a}" for a in ("x", "y", "z", "phi", "theta", "psi")))
N_METRICS = len(METRICS)
FINAL_ETA = 16


@njit_inline
def init_accumulator(acc: Vec) -> None:
    for i in range(N_ACC):
        acc[i] = 0.0
    acc[REACH] = math.nan


@njit_inline
def accumulate(acc: Vec, k: int, t: float, eta: Vec, eta_d: dyn.V6, T: Vec, any_sat: bool,
               s: dyn.V6, gamma: Vec, authority: dyn.V6 | Vec, t_settle: float,
               s_band: float) -> None:
    """Row k (time t) into the accumulator: the state at t_k, the thrusts over the step."""
    d2 = 0.0
    for i in range(3):
        d2 += (eta_d[i] - eta[i]) ** 2
    dist = math.sqrt(d2)
    if t >= t_settle - 1e-9:
        acc[SQ_ERR] += d2
        acc[LATE_N] += 1.0
        acc[MAX_ERR] = max(acc[MAX_ERR], dist)
        for i in range(3):
            acc[MAX_ATT + i] = max(acc[MAX_ATT + i], abs(wrap(eta_d[3 + i] - eta[3 + i])))
    # whole-run figures: used when the run ends before t_settle
    acc[SQ_ALL] += d2
    acc[MAX_ALL] = max(acc[MAX_ALL], dist)
    for i in range(3):
        acc[ATT_ALL + i] = max(acc[ATT_ALL + i], abs(wrap(eta_d[3 + i] - eta[3 + i])))
    if math.isnan(acc[REACH]):
        inside = True
        for i in range(6):
            if not abs(s[i]) < s_band:
                inside = False
        if inside:
            acc[REACH] = t
    if any_sat:
        acc[SAT_STEPS] += 1.0
    if k > 0:
        for i in range(6):
            acc[CHATTER] += abs(T[i] - acc[T_PREV + i])
    for i in range(6):
        acc[T_PREV + i] = T[i]
        acc[T_SQ] += T[i] * T[i]
    for i in range(6):
        acc[PEAK + i] = max(acc[PEAK + i], abs(gamma[i]))
        if abs(gamma[i]) > authority[i]:
            acc[EXCEEDED] = 1.0


@njit
def finish(acc: Vec, n: int, out: Vec) -> None:
    """The metric vector (order METRICS, final eta left as it is) of n accumulated rows."""
    sq_err, late_n, max_err = acc[SQ_ERR], acc[LATE_N], acc[MAX_ERR]
    att = acc[MAX_ATT:MAX_ATT + 3]
    if late_n == 0.0:  # short runs: the whole run
        sq_err, late_n, max_err = acc[SQ_ALL], float(n), acc[MAX_ALL]
        att = acc[ATT_ALL:ATT_ALL + 3]
    out[0] = math.sqrt(sq_err / late_n)
    out[1] = max_err
    out[2], out[3], out[4] = att[0], att[1], att[2]
    out[5] = acc[REACH]
    out[6] = acc[SAT_STEPS] / n
    out[7] = acc[CHATTER] / max(n - 1, 1)
    out[8] = acc[T_SQ] / (6 * n)
    for i in range(6):
        out[9 + i] = acc[PEAK + i]
    out[15] = acc[EXCEEDED]


@njit
def metrics_of_log(m: Vec, t: Vec, eta: Vec,
                   eta_d: Vec, thrust: Vec,
                   saturated: Vec, s: Vec,
                   vc_ned: Vec, authority: Vec,
                   t_settle: float, s_band: float, out: Vec) -> None:
    """The metric vector of logged rows (the accumulation the compiled run does on the fly)."""
    acc = np.empty(N_ACC)
    gamma = np.empty(6)
    init_accumulator(acc)
    n = t.shape[0]
    for k in range(n):
        dyn.disturbance(m, dyn.trig(eta[k]), vc_ned[k], gamma)
        any_sat = False
        for j in range(6):
            if saturated[k, j] != 0.0:
                any_sat = True
        accumulate(acc, k, t[k], eta[k], dyn.take6(eta_d[k], 0), thrust[k], any_sat,
                   dyn.take6(s[k], 0), gamma, authority, t_settle, s_band)
    finish(acc, n, out)
    for i in range(6):
        out[FINAL_ETA + i] = eta[n - 1, i]


def disturbance_history(model: VehicleModel, eta: Vec, vc_ned: Vec) -> Vec:
    """gamma(t) of eq. (20) for every logged step, (N, 6)."""
    m = dyn.model_vector(model)
    out = np.empty((len(eta), 6))
    for k, (e, v) in enumerate(zip(eta, vc_ned, strict=True)):
        dyn.disturbance(m, dyn.trig(np.ascontiguousarray(e, dtype=float)),
                        np.ascontiguousarray(v, dtype=float), out[k])
    return out


def reach_time(t: Vec, s: Vec, band: float = S_BAND) -> float:
    inside = np.all(np.abs(s) < band, axis=1)
    idx = np.flatnonzero(inside)
    return float(t[idx[0]]) if idx.size else float("nan")


def metric_vector(model: VehicleModel, t: Vec, eta: Vec, eta_d: Vec, thrust: Vec,
                  saturated: NDArray[np.bool_], s: Vec, vc_ned: Vec,
                  authority: Vec | None = None, t_settle: float = T_SETTLE) -> Vec:
    """``metrics_of_log`` for numpy arrays (order METRICS); ``authority``: the thrusters'
    (``thrust_authority``), default infinite (never exceeded)."""
    def f(x: Vec | NDArray[np.bool_]) -> Vec:
        return np.ascontiguousarray(x, dtype=float)

    out = np.empty(N_METRICS)
    auth = np.full(6, np.inf) if authority is None else f(authority)
    metrics_of_log(dyn.model_vector(model), f(t), f(eta), f(eta_d), f(thrust), f(saturated),
                   f(s), f(vc_ned), auth, float(t_settle), S_BAND, out)
    return out


def compute_metrics(
    model: VehicleModel,
    t: Vec,
    eta: Vec,
    eta_d: Vec,
    thrust: Vec,
    saturated: NDArray[np.bool_],
    s: Vec,
    vc_ned: Vec,
    t_settle: float = T_SETTLE,
) -> RunMetrics:
    v = metric_vector(model, t, eta, eta_d, thrust, saturated, s, vc_ned, t_settle=t_settle)
    reach = float(v[5]) if np.isfinite(s).all() else float("nan")
    return RunMetrics(
        rmse_pos=float(v[0]), max_pos_err=float(v[1]),
        max_att_err=(float(v[2]), float(v[3]), float(v[4])), reach_time=reach,
        sat_fraction=float(v[6]), chattering=float(v[7]), mean_sq_thrust=float(v[8]),
        peak_disturbance=tuple(float(x) for x in v[9:15]),  # type: ignore[arg-type]
    )

