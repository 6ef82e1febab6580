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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from autopilot.core.angles import wrap_to_pi
from autopilot.core.model import Vec, VehicleModel
from autopilot.core.plant import body_current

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


def disturbance_history(model: VehicleModel, eta: Vec, vc_ned: Vec) -> Vec:
    """gamma(t) of eq. (20) for every logged step, (N, 6)."""
    pairs = zip(eta, vc_ned, strict=True)
    return np.array([model.disturbance(body_current(e, v)) for e, v in pairs])


def reach_time(t: Vec, s: Vec, band: float = S_BAND) -> float:
    inside = np.all(np.abs(s) < band, axis=1)
    idx = np.flatnonzero(inside)
    return float(t[idx[0]]) if idx.size else float("nan")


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
    late = t >= t_settle - 1e-9
    if not late.any():
        late = np.ones_like(t, dtype=bool)  # short runs: use the whole run
    pos_err = np.linalg.norm(eta_d[late, :3] - eta[late, :3], axis=1)
    att_err = np.abs(wrap_to_pi(eta_d[late, 3:] - eta[late, 3:])).max(axis=0)
    dT = np.abs(np.diff(thrust, axis=0)).sum(axis=1)
    gamma = disturbance_history(model, eta, vc_ned)
    return RunMetrics(
        rmse_pos=float(np.sqrt(np.mean(pos_err**2))),
        max_pos_err=float(pos_err.max()),
        max_att_err=tuple(float(a) for a in att_err),  # type: ignore[arg-type]
        reach_time=reach_time(t, s) if np.isfinite(s).all() else float("nan"),
        sat_fraction=float(np.mean(saturated.any(axis=1))),
        chattering=float(dT.mean()) if dT.size else 0.0,
        mean_sq_thrust=float(np.mean(thrust**2)),
        peak_disturbance=tuple(float(g) for g in np.abs(gamma).max(axis=0)),  # type: ignore[arg-type]
    )
