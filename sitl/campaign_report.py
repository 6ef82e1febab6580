"""Per-run metrics CSV, summary and distribution plot of a batch (``uuv-sim --runs``)."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from sitl.batch import BatchResult

AX3 = ("phi", "theta", "psi")
AX6 = ("x", "y", "z", "phi", "theta", "psi")


def per_run_rows(b: BatchResult) -> list[dict[str, float]]:
    rows = []
    for i, seed in enumerate(b.seeds):
        row: dict[str, float] = {"seed": int(seed), "rmse_pos": b.rmse_pos[i],
                                 "max_pos_err": b.max_pos_err[i]}
        row.update({f"max_att_err_{a}": b.max_att_err[i, j] for j, a in enumerate(AX3)})
        row.update({"reach_time": b.reach_time[i], "sat_fraction": b.sat_fraction[i],
                    "chattering": b.chattering[i], "mean_sq_thrust": b.mean_sq_thrust[i]})
        row.update({f"peak_disturbance_{a}": b.peak_disturbance[i, j]
                    for j, a in enumerate(AX6)})
        row["exceeded_authority"] = int(b.exceeded_authority[i])
        rows.append(row)
    return rows


def write_runs_csv(path: str | os.PathLike[str], b: BatchResult,
                   params: dict[str, float | str]) -> None:
    rows = per_run_rows(b)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        fields = list(rows[0]) + sorted(params)
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({**{k: repr(float(v)) if isinstance(v, float) else v
                           for k, v in r.items()}, **params})


def summary(b: BatchResult) -> str:
    def stats(x: np.ndarray) -> str:
        x = x[np.isfinite(x)]
        if x.size == 0:
            return "n/a"
        return (f"median {np.median(x):.4g}  p95 {np.percentile(x, 95):.4g}  "
                f"worst {np.max(x):.4g}")

    lines = [f"{b.seeds.size} runs, seeds {b.seeds.min()} ... {b.seeds.max()}",
             f"position RMSE after 20 s (m)   {stats(b.rmse_pos)}",
             f"max position error (m)          {stats(b.max_pos_err)}",
             f"reaching time (s)               {stats(b.reach_time)}"
             f"  (never: {int(np.isnan(b.reach_time).sum())})",
             f"saturation fraction             {stats(b.sat_fraction)}",
             f"chattering index (N/step)       {stats(b.chattering)}",
             f"mean squared thrust (N^2)       {stats(b.mean_sq_thrust)}",
             f"runs whose current exceeded thrust authority on some axis: "
             f"{b.exceeded_authority.mean() * 100:.1f} %"]
    return "\n".join(lines)


def distribution_plot(path: str | os.PathLike[str], b: BatchResult) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, data, label in ((axes[0], b.rmse_pos, "position RMSE after 20 s [m]"),
                            (axes[1], b.chattering, "chattering index [N/step]"),
                            (axes[2], b.sat_fraction * 100, "saturated steps [%]")):
        ax.hist(data[np.isfinite(data)], bins=30)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{b.seeds.size} runs, paper currents (one seed each)")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
