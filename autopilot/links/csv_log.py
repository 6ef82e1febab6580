"""Simulation CSV log: the column contract shared by uuv-sim, uuv-plot and later processes.

Row k: state (eta, nu) at t_k, reference at t_k, thrusts applied over [t_k, t_k + dt) (after
saturation), K1 and s computed at t_k, current velocity in NED applied over that step.
Full float precision (repr), SI units, radians.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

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


class CsvLogError(ValueError):
    pass


def rows_from_arrays(
    t: NDArray[np.float64], eta: NDArray[np.float64], nu: NDArray[np.float64],
    eta_d: NDArray[np.float64], thrust: NDArray[np.float64], K1: NDArray[np.float64],
    s: NDArray[np.float64], vc_ned: NDArray[np.float64],
) -> NDArray[np.float64]:
    return np.column_stack([t, eta, nu, eta_d, thrust, K1, s, vc_ned])


def write_csv(path: str | os.PathLike[str], rows: NDArray[np.float64]) -> None:
    """Write rows (N, len(COLUMNS)) with the header; floats as repr (round-trip exact)."""
    if rows.ndim != 2 or rows.shape[1] != len(COLUMNS):
        raise CsvLogError(f"expected {len(COLUMNS)} columns, got shape {rows.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="ascii", newline="\n") as fh:
        fh.write(HEADER + "\n")
        for row in rows.tolist():
            fh.write(",".join(map(repr, row)) + "\n")
    os.replace(tmp, path)


def read_csv(path: str | os.PathLike[str]) -> Mapping[str, NDArray[np.float64]]:
    """Read a log back as a column name -> array mapping; reject a wrong header."""
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip()
        if header != HEADER:
            raise CsvLogError(f"{path}: not a uuv-sim log (unexpected header)")
        try:
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise CsvLogError(f"{path}: malformed row ({exc})") from None
    if data.shape[0] == 0:
        raise CsvLogError(f"{path}: the log has no rows")
    return {name: data[:, i] for i, name in enumerate(COLUMNS)}
