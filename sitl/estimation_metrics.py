"""How well the onboard estimator knew the state: the autopilot's log (the estimate it flew on,
with its standard deviations ``sd_*``) against the SITL's (the truth), joined on t.

Per axis: the RMSE of the estimation error e = estimate - truth (angles wrapped to (-pi, pi],
ERRATA 15), and the fraction of samples with |e| <= 2 sd (about 95 % for a consistent filter
with Gaussian errors; far above: pessimistic, far below: overconfident). The horizontal drift
is the final horizontal position error over the horizontal distance the vehicle travelled.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from autopilot.core.angles import wrap_to_pi
from autopilot.links.csv_log import SD_COLUMNS

Log = Mapping[str, NDArray[np.floating[Any]]]
AXES = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w")
ANGLES = frozenset({"phi", "theta", "psi"})


@dataclass(frozen=True)
class EstimationMetrics:
    t: NDArray[np.float64]  # s, the rows both logs have, the estimate's sd known
    error: dict[str, NDArray[np.floating[Any]]]  # estimate - truth, per axis
    sd: dict[str, NDArray[np.floating[Any]]]  # the estimate's standard deviation, per axis
    rmse: dict[str, float]
    within_2sd: dict[str, float]  # fraction of samples with |error| <= 2 sd
    drift: float  # m, final horizontal error
    distance: float  # m, horizontal distance travelled (truth)

    @property
    def drift_fraction(self) -> float:
        return self.drift / self.distance if self.distance > 0 else float("nan")

    @property
    def horizontal_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.error["x"] ** 2 + self.error["y"] ** 2)))


def has_estimate(log: Log) -> bool:
    """The log is an autopilot's flown on its estimator: sd columns with values."""
    return "sd_x" in log and bool(np.isfinite(np.asarray(log["sd_x"])).any())


def estimation_metrics(truth: Log, est: Log) -> EstimationMetrics | None:
    """The estimate's errors against the truth; None when the logs share no row with a known
    sd."""
    kt = np.rint(np.asarray(truth["t"]) * 1e6).astype(np.int64)
    ke = np.rint(np.asarray(est["t"]) * 1e6).astype(np.int64)
    common, it, ie = np.intersect1d(kt, ke, return_indices=True)
    keep = np.isfinite(np.asarray(est["sd_x"])[ie])
    it, ie = it[keep], ie[keep]
    if it.size == 0:
        return None
    error: dict[str, NDArray[np.floating[Any]]] = {}
    sd: dict[str, NDArray[np.floating[Any]]] = {}
    for a, s in zip(AXES, SD_COLUMNS, strict=True):
        e = np.asarray(est[a])[ie] - np.asarray(truth[a])[it]
        error[a] = wrap_to_pi(e) if a in ANGLES else e
        sd[a] = np.asarray(est[s])[ie]
    rmse = {a: float(np.sqrt(np.mean(e ** 2))) for a, e in error.items()}
    within = {a: float(np.mean(np.abs(error[a]) <= 2.0 * sd[a])) for a in AXES}
    x, y = np.asarray(truth["x"])[it], np.asarray(truth["y"])[it]
    distance = float(np.sum(np.hypot(np.diff(x), np.diff(y))))
    drift = float(np.hypot(error["x"][-1], error["y"][-1]))
    return EstimationMetrics(common[keep] * 1e-6, error, sd, rmse, within, drift, distance)


def format_estimation(m: EstimationMetrics) -> str:
    """The table uuv-plot --metrics and make demo print."""
    unit = {a: ("deg", 180.0 / np.pi) if a in ANGLES else ("m/s", 1.0) if a in "uvw"
            else ("m", 1.0) for a in AXES}
    lines = [f"estimation error over {m.t[-1] - m.t[0]:.1f} s ({m.t.size} rows): estimate "
             "(autopilot) - truth (SITL)",
             "| axis | RMSE | within 2 sd |", "|---|---|---|"]
    for a in AXES:
        u, k = unit[a]
        lines.append(f"| {a} | {m.rmse[a] * k:.4g} {u} | {100 * m.within_2sd[a]:.1f} % |")
    lines.append(f"horizontal RMSE {m.horizontal_rmse:.3f} m; drift {m.drift:.3f} m over "
                 f"{m.distance:.1f} m travelled ({100 * m.drift_fraction:.2f} % of distance)")
    return "\n".join(lines)
