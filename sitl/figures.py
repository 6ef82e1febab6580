"""The paper's Figs. 2-7 from a run log (column name -> array, the CSV schema), and the
onboard estimator's error against the truth with its 2-sigma band."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from autopilot.core.model import VehicleModel  # noqa: E402
from sitl.estimation_metrics import AXES as EST_AXES  # noqa: E402
from sitl.estimation_metrics import EstimationMetrics  # noqa: E402
from sitl.metrics import disturbance_history  # noqa: E402

AX = ("x", "y", "z", "phi", "theta", "psi")
AX_TEX = ("x", "y", "z", r"\phi", r"\theta", r"\psi")
UNITS = ("m", "m", "m", "rad", "rad", "rad")
Log = Mapping[str, np.ndarray]


def _cols(log: Log, names: list[str]) -> np.ndarray:
    return np.column_stack([np.asarray(log[n]) for n in names])


def fig2_trajectory(log: Log) -> Figure:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(log["x_d"], log["y_d"], log["z_d"], "r--", lw=1.2, label="reference")
    ax.plot(log["x"], log["y"], log["z"], "b-", lw=1.0, label="UUV")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m] (down)")
    ax.invert_zaxis()  # NED: depth increases downwards
    ax.set_title("Fig. 2: desired vs UUV trajectory")
    ax.legend()
    return fig


def fig3_disturbances(log: Log, model: VehicleModel) -> Figure:
    eta = _cols(log, list(AX))
    vc = _cols(log, ["vc_n", "vc_e", "vc_d"])
    gamma = disturbance_history(model, eta, vc)
    t = log["t"]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for i in range(3):
        top.plot(t, gamma[:, i], lw=0.8, label=rf"$\gamma_{{{AX_TEX[i]}}}$")
    for i in range(3):
        bottom.plot(t, gamma[:, 3 + i], lw=0.8, label=rf"$\gamma_{{{AX_TEX[3 + i]}}}$")
    top.set_ylabel("force [N]")
    bottom.set_ylabel("torque [N m]")
    bottom.set_xlabel("t [s]")
    top.set_title(r"Fig. 3: current-induced disturbances $\gamma$, eq. (20)")
    for a in (top, bottom):
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", ncol=3)
    return fig


def _six(log: Log, title: str, series: list[tuple[str, str, str]], ylabels: list[str],
         hlines: tuple[float, ...] = ()) -> Figure:
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    t = log["t"]
    for i, ax in enumerate(axes.T.flat):
        for pattern, style, label in series:
            ax.plot(t, log[pattern.format(a=AX[i], i=i + 1)], style, lw=0.9, label=label)
        for h in hlines:
            ax.axhline(h, color="k", ls=":", lw=0.8)
        ax.set_ylabel(ylabels[i])
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if len(series) > 1:
        axes[0, 0].legend(loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig4_states(log: Log) -> Figure:
    labels = [rf"${a}$ [{u}]" for a, u in zip(AX_TEX, UNITS, strict=True)]
    return _six(log, "Fig. 4: UUV states vs desired trajectory",
                [("{a}_d", "r--", "reference"), ("{a}", "b-", "UUV")], labels)


def fig5_sliding(log: Log) -> Figure:
    labels = [rf"$s_{{{a}}}$ [{u}]" for a, u in zip(AX_TEX, UNITS, strict=True)]
    return _six(log, "Fig. 5: sliding surfaces, eq. (24)", [("s_{a}", "b-", "s")], labels)


def fig6_gains(log: Log) -> Figure:
    labels = [rf"$K_{{1,{a}}}$" for a in AX_TEX]
    return _six(log, "Fig. 6: adaptive gains, eq. (28)", [("K1_{a}", "b-", "K1")], labels)


def fig7_thrusters(log: Log, thrust_max: float) -> Figure:
    labels = [f"$T_{i}$ [N]" for i in range(1, 7)]
    fig = _six(log, "Fig. 7: thruster signals (after saturation)",
               [("T{i}", "b-", "thrust")], labels, hlines=(-thrust_max, thrust_max))
    return fig


def write_figures(log: Log, outdir: str | os.PathLike[str], model: VehicleModel,
                  thrust_max: float = 35.0) -> list[Path]:
    """Write fig2 ... fig7 PNGs into outdir; figures 5 and 6 only when the log has s and K1."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, Figure]] = [
        ("fig2_trajectory.png", fig2_trajectory(log)),
        ("fig3_disturbances.png", fig3_disturbances(log, model)),
        ("fig4_states.png", fig4_states(log)),
    ]
    if np.isfinite(np.asarray(log["s_x"])).any():
        figures.append(("fig5_sliding_surfaces.png", fig5_sliding(log)))
    if np.isfinite(np.asarray(log["K1_x"])).any():
        figures.append(("fig6_adaptive_gains.png", fig6_gains(log)))
    figures.append(("fig7_thrusters.png", fig7_thrusters(log, thrust_max)))
    paths = []
    for name, fig in figures:
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def estimation_figure(m: EstimationMetrics) -> Figure:
    """Estimate - truth per axis with the estimate's +-2 sd band (shaded): a consistent filter
    keeps about 95 % of the error inside."""
    fig, axes = plt.subplots(3, 3, figsize=(12, 8), sharex=True)
    for ax, a in zip(axes.T.flat, EST_AXES, strict=True):
        k = 180.0 / np.pi if a in ("phi", "theta", "psi") else 1.0
        unit = "deg" if k != 1.0 else "m/s" if a in "uvw" else "m"
        band = 2.0 * m.sd[a] * k
        ax.fill_between(m.t, -band, band, color="tab:blue", alpha=0.2, lw=0, label="±2σ")
        ax.plot(m.t, m.error[a] * k, "k-", lw=0.7, label="estimate - truth")
        ax.set_ylabel(f"{a} [{unit}]")
        ax.set_title(f"RMSE {m.rmse[a] * k:.3g} {unit}, {100 * m.within_2sd[a]:.0f} % in ±2σ",
                     fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"onboard estimator: error against the truth (drift {m.drift:.3f} m over "
                 f"{m.distance:.1f} m, {100 * m.drift_fraction:.2f} %)")
    fig.tight_layout()
    return fig


def write_estimation_figure(m: EstimationMetrics, outdir: str | os.PathLike[str]) -> Path:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "estimation_error.png"
    fig = estimation_figure(m)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
