"""Simulation CSV log: the column contract shared by uuv-sim, uuv-plot and later processes.

Row k: state (eta, nu) at t_k, reference at t_k, thrusts applied over [t_k, t_k + dt) (after
saturation), K1 and s computed at t_k, current velocity in NED applied over that step.
Full float precision (repr), SI units, radians.

The autopilot's log, when it flies on its onboard estimator (NAV_SOURCE 1, 2), has the state
it controlled on (the estimate) in the contract columns and appends the estimate's standard
deviations ``SD_COLUMNS`` (NED position, zyx Euler angles, body velocities); ``read_csv``
returns them when present. The SITL's log keeps the truth in the same contract columns.
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

AX = ("x", "y", "z", "phi", "theta", "psi")
COLUMNS: tuple[str, ...] = (
    "t",
    "x", "y", "z", "phi", "theta", "psi",
    "u", "v", "w", "p", "q", "r",
    *(f"{a}_d" for a in AX),
    *(f"T{i}" for i in range(1, 7)),
    *(f"K1_{a}" for a in AX),
    *(f"s_{a}" for a in AX),
    "vc_n", "vc_e", "vc_d",
)
HEADER = ",".join(COLUMNS)
SD_COLUMNS: tuple[str, ...] = ("sd_x", "sd_y", "sd_z", "sd_phi", "sd_theta", "sd_psi",
                               "sd_u", "sd_v", "sd_w")
SD_HEADER = HEADER + "," + ",".join(SD_COLUMNS)
Arr = NDArray[np.floating[Any]]


class CsvLogError(ValueError):
    pass


def rows_from_arrays(t: Arr, eta: Arr, nu: Arr, eta_d: Arr, thrust: Arr, K1: Arr, s: Arr,
                     vc_ned: Arr) -> Arr:
    return np.column_stack([t, eta, nu, eta_d, thrust, K1, s, vc_ned])


def write_csv(path: str | os.PathLike[str], rows: Arr) -> None:
    """Write rows (N, len(COLUMNS)) with the header; floats as repr (round-trip exact)."""
    if rows.ndim != 2 or rows.shape[1] != len(COLUMNS):
        raise CsvLogError(f"expected {len(COLUMNS)} columns, got shape {rows.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with CsvLogWriter(tmp) as w:
        for row in rows.tolist():
            w.write_row(row)
    os.replace(tmp, path)


class CsvLogWriter:
    """Streaming writer for long runs (the processes): one row per control step."""

    def __init__(self, path: str | os.PathLike[str], with_sd: bool = False) -> None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        self.with_sd = with_sd  # rows carry the SD_COLUMNS after the contract's
        self._fh = open(p, "w", encoding="ascii", newline="\n")  # noqa: SIM115
        self._fh.write((SD_HEADER if with_sd else HEADER) + "\n")

    def write_row(self, row: list[float]) -> None:
        self._fh.write(",".join(map(repr, row)) + "\n")

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> CsvLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


NAN6 = [float("nan")] * 6
NAN3 = [float("nan")] * 3
NAN9 = [float("nan")] * 9


def merge_logs(logs: list[Mapping[str, Arr]]) -> dict[str, Arr]:
    """Join logs of one run (the SITL's plant side, the autopilot's controller side) on t.

    Rows are matched on t rounded to the microsecond (the navigation timestamp resolution);
    only rows present in every log are kept; for each column the first finite value wins.
    """
    keys = [np.rint(np.asarray(log["t"]) * 1e6).astype(np.int64) for log in logs]
    common = keys[0]
    for k in keys[1:]:
        common = np.intersect1d(common, k)
    out: dict[str, Arr] = {}
    index = [np.searchsorted(k, common) if np.all(np.diff(k) > 0)
             else np.array([np.flatnonzero(k == c)[0] for c in common]) for k in keys]
    for name in COLUMNS:
        merged = np.full(common.size, np.nan)
        for log, idx in zip(logs, index, strict=True):
            col = np.asarray(log[name])[idx]
            fill = ~np.isfinite(merged) & np.isfinite(col)
            merged[fill] = col[fill]
        out[name] = merged
    out["t"] = common * 1e-6
    return out


def read_csv(path: str | os.PathLike[str]) -> Mapping[str, Arr]:
    """Read a log back as a column name -> array mapping (with the SD_COLUMNS when the log
    has them); reject a wrong header."""
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip()
        if header not in (HEADER, SD_HEADER):
            raise CsvLogError(f"{path}: not a uuv-sim log (unexpected header)")
        body = fh.read()
    names = COLUMNS if header == HEADER else COLUMNS + SD_COLUMNS
    if not body.strip():
        raise CsvLogError(f"{path}: the log has no rows")
    try:
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)
    except ValueError as exc:
        raise CsvLogError(f"{path}: malformed row ({exc})") from None
    if data.shape[1] != len(names):
        raise CsvLogError(
            f"{path}: malformed row (expected {len(names)} columns, got {data.shape[1]})")
    return {name: data[:, i] for i, name in enumerate(names)}
