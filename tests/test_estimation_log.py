"""The estimate in the logs (issue 16): the autopilot's CSV, flown on its onboard estimator, has
the estimate in the contract columns and its standard deviations sd_x ... sd_w after them;
the SITL's CSV keeps the truth; uuv-plot given both draws the estimation error with its
2-sigma band and prints the estimation table and the drift per distance travelled."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from autopilot.core.angles import wrap_to_pi
from autopilot.links.csv_log import COLUMNS, SD_COLUMNS, read_csv
from sitl.estimation_metrics import estimation_metrics, format_estimation
from tests.conftest import run_cli
from tests.mavclient import free_udp_port


def test_the_autopilot_logs_its_estimate_and_uuv_plot_compares_it_with_the_truth(
        tmp_path: Path) -> None:
    proc = run_cli("uuv-stack", "--speedup", "0", "--duration", "30", "--currents", "off",
                   "--set", "NAV_SOURCE=1", "--set", "SIM_INTEG=1", "--arm-on-start",
                   "--trajectory", "paper-helix", "--log-dir", str(tmp_path),
                   "--state-dir", str(tmp_path / "state"), "--mavlink",
                   f"udpout:127.0.0.1:{free_udp_port()}", timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    header = (tmp_path / "autopilot.csv").read_text().split("\n", 1)[0].split(",")
    assert header == [*COLUMNS, *SD_COLUMNS]
    ap, si = read_csv(tmp_path / "autopilot.csv"), read_csv(tmp_path / "sitl.csv")
    assert "sd_x" not in si  # the SITL's log is the truth, in the contract's columns only
    aligned = np.isfinite(ap["sd_x"])
    assert aligned.any() and np.isfinite(ap["x_d"][aligned]).any()
    for c in SD_COLUMNS:  # standard deviations: positive wherever the filter runs
        assert (ap[c][aligned] > 0).all(), c
    # the same errors computed here from the two files, joined on t, angles wrapped
    m = estimation_metrics(si, ap)
    assert m is not None
    rows = np.flatnonzero(np.isin(np.rint(si["t"] * 1e6), np.rint(ap["t"][aligned] * 1e6)))
    assert m.t.size == rows.size
    e_psi = wrap_to_pi(ap["psi"][aligned] - si["psi"][rows])
    assert np.isclose(m.rmse["psi"], np.sqrt(np.mean(e_psi ** 2)))
    e_u = ap["u"][aligned] - si["u"][rows]
    assert np.isclose(m.within_2sd["u"], np.mean(np.abs(e_u) <= 2 * ap["sd_u"][aligned]))
    # the true pose must track within 0.25 m (issue 16), so the estimate's own horizontal
    # error, a part of that, must be under it (measured 0.11 m over these 30 s)
    assert m.horizontal_rmse <= 0.25, m.horizontal_rmse
    plots = tmp_path / "plots"
    out = run_cli("uuv-plot", str(tmp_path / "sitl.csv"), str(tmp_path / "autopilot.csv"),
                  "--metrics", "--out", str(plots))
    assert out.returncode == 0, out.stderr
    assert format_estimation(m) in out.stdout
    assert (plots / "estimation_error.png").stat().st_size > 10_000
    alone = run_cli("uuv-plot", str(tmp_path / "autopilot.csv"), "--metrics", "--no-figures")
    assert alone.returncode == 0 and "estimation error" not in alone.stdout  # no truth given
