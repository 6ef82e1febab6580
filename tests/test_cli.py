"""uuv-sim and uuv-plot as real processes: outputs, the CSV contract, and bad input."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from autopilot.links.csv_log import COLUMNS, HEADER, read_csv
from autopilot.vehicle import config
from autopilot.vehicle.param_registry import ParamSet
from sitl.metrics import compute_metrics
from sitl.simulation import simulate
from tests.conftest import BIN, run_cli

CONTRACT = ("t,x,y,z,phi,theta,psi,u,v,w,p,q,r,x_d,y_d,z_d,phi_d,theta_d,psi_d,T1,T2,T3,T4,T5,T6,"
            "K1_x,K1_y,K1_z,K1_phi,K1_theta,K1_psi,s_x,s_y,s_z,s_phi,s_theta,s_psi,vc_n,vc_e,vc_d")


def test_header_is_the_issue_contract() -> None:
    assert HEADER == CONTRACT and len(COLUMNS) == 40  # 1 + 6 * 6 + 3


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    d = tmp_path_factory.mktemp("sim")
    proc = run_cli("uuv-sim", "--duration", "2", "--seed", "5", "--log", str(d / "run.csv"),
                   "--plots", str(d / "plots"))
    assert proc.returncode == 0, proc.stderr
    return d, proc.stdout


def test_sim_log_rows(short_run: tuple[Path, str]) -> None:
    d, stdout = short_run
    assert "position RMSE" in stdout and "chattering index" in stdout
    text = (d / "run.csv").read_text().splitlines()
    assert text[0] == CONTRACT
    assert len(text) == 1 + 200  # 2 s at 0.01 s: rows t_0 ... t_199
    log = read_csv(d / "run.csv")
    # Row 0: eta(0) = nu(0) = 0; reference (29) at t = 0 is (0.5, 2, 0.5, 0, 0, 0);
    # V_c(0) = kappa = 0.5 m/s along (c alpha c beta, s beta, s alpha c beta) of eq. (18);
    # K1(0) = (1.4, 0.01, 0.01, 6, 1.2, 7) (ERRATA 10); s(0) = e(0) + alpha sig(e_dot(0))^beta
    # with e_dot(0) = eta_dot_d(0) = (0.5, 0, 1/40, 0, 0, 0):
    #   s_x = 0.5 + 1.8 * 0.5^1.5 = 1.13640, s_z = 0.5 + 1.8 * 0.025^1.5 = 0.50711.
    row0 = {c: float(log[c][0]) for c in COLUMNS}
    assert row0["t"] == 0.0
    assert all(row0[c] == 0.0 for c in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w"))
    assert (row0["x_d"], row0["y_d"], row0["z_d"]) == (0.5, 2.0, 0.5)
    a, b = 0.2617, 0.6108
    np.testing.assert_allclose([row0["vc_n"], row0["vc_e"], row0["vc_d"]],
                               [0.5 * math.cos(a) * math.cos(b), 0.5 * math.sin(b),
                                0.5 * math.sin(a) * math.cos(b)], rtol=1e-15)
    np.testing.assert_array_equal([row0[f"K1_{x}"] for x in ("x", "y", "z", "phi", "theta", "psi")],
                                  [1.4, 0.01, 0.01, 6, 1.2, 7])
    assert row0["s_x"] == pytest.approx(0.5 + 1.8 * 0.5**1.5, rel=1e-12)
    assert row0["s_z"] == pytest.approx(0.5 + 1.8 * 0.025**1.5, rel=1e-12)
    # Row k + 1 follows from row k by the Euler step: z[1] = z[0] + dt * w[0] = 0 (w(0) = 0),
    # w[1] = dt * nu_dot_w[0], and all thrusts are within +-35 N.
    assert float(log["z"][1]) == 0.0
    assert np.abs(np.column_stack([log[f"T{i}"] for i in range(1, 7)])).max() <= 35.0
    assert np.all(np.diff(log["t"]) == pytest.approx(0.01))


def test_sim_writes_every_figure(short_run: tuple[Path, str]) -> None:
    d, _ = short_run
    names = sorted(p.name for p in (d / "plots").glob("*.png"))
    assert names == ["fig2_trajectory.png", "fig3_disturbances.png", "fig4_states.png",
                     "fig5_sliding_surfaces.png", "fig6_adaptive_gains.png", "fig7_thrusters.png"]
    for p in (d / "plots").glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_plot_from_csv(short_run: tuple[Path, str], tmp_path: Path) -> None:
    d, _ = short_run
    proc = run_cli("uuv-plot", str(d / "run.csv"), "--out", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    assert len(list((tmp_path / "figs").glob("fig*.png"))) == 6


def test_log_round_trips_exactly(short_run: tuple[Path, str], tmp_path: Path) -> None:
    # repr floats: the same run with the same seed writes byte-identical logs.
    d, _ = short_run
    proc = run_cli("uuv-sim", "--duration", "2", "--seed", "5", "--quiet",
                   "--log", str(tmp_path / "again.csv"))
    assert proc.returncode == 0 and proc.stdout == ""
    assert (tmp_path / "again.csv").read_bytes() == (d / "run.csv").read_bytes()


def test_params_and_flags_reach_the_run(tmp_path: Path) -> None:
    # A .parm file setting SIM_DT 0.02 halves the row count; --dt overrides the file.
    f = tmp_path / "p.parm"
    f.write_text("SIM_DT 0.02\nCUR_MODEL 0\n")
    proc = run_cli("uuv-sim", "--duration", "1", "--params", str(f), "--quiet",
                   "--log", str(tmp_path / "a.csv"))
    assert proc.returncode == 0, proc.stderr
    log = read_csv(tmp_path / "a.csv")
    assert log["t"].size == 50 and np.all(log["vc_n"] == 0.0)
    proc = run_cli("uuv-sim", "--duration", "1", "--params", str(f), "--dt", "0.005", "--quiet",
                   "--log", str(tmp_path / "b.csv"))
    assert read_csv(tmp_path / "b.csv")["t"].size == 200


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--duration", "-1"], "--duration must be a positive number"),
        (["--duration", "abc"], "argument --duration: invalid float value: 'abc'"),
        (["--currents", "storm"], "argument --currents: invalid choice: 'storm'"),
        (["--controller", "lqr"], "argument --controller: invalid choice"),
        (["--dt", "5"], "SIM_DT: value 5 is out of range [0.0001, 1]"),
        (["--set", "ASMC_BETA_X=3"], "ASMC_BETA_X: value 3 is out of range"),
        (["--set", "NOPE=1"], "unknown parameter 'NOPE'"),
        (["--set", "SIM_DT"], "--set expects NAME=VALUE"),
        (["--params", "/nonexistent.parm"], "/nonexistent.parm: cannot read parameter file"),
        (["--seed", "-4"], "SIM_SEED: value -4 is out of range"),
        (["--set", "GUID_CUR_HDG=1"], "GUID_CUR_HDG 1 needs the disturbance observer"),
    ],
)
def test_sim_bad_input_is_one_line_exit_2(args: list[str], message: str) -> None:
    proc = run_cli("uuv-sim", "--duration", "0.1", *args)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("uuv-sim: error: ") and message in proc.stderr


def test_sim_into_a_reader_that_stops_early_ends_quietly() -> None:
    """``uuv-sim | head -1`` where head has gone before uuv-sim writes: the pipe is closed
    here at once, while uuv-sim is still starting (its imports alone take longer than that),
    so its first write finds no reader. It ends as a Unix tool ends on SIGPIPE, exit code
    128 + 13 = 141, with nothing on stderr (it printed a BrokenPipeError traceback)."""
    proc = subprocess.Popen([str(BIN / "uuv-sim"), "--duration", "5"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    assert proc.wait(timeout=120) == 141
    assert proc.stderr.read() == ""


def test_sim_bad_parm_file_names_file_line_parameter(tmp_path: Path) -> None:
    f = tmp_path / "bad.parm"
    f.write_text("# my gains\nASMC_K2_X 0.8\nASMC_K2_Q 1\n")
    proc = run_cli("uuv-sim", "--params", str(f))
    assert proc.returncode == 2
    assert proc.stderr == f"uuv-sim: error: {f}:3: unknown parameter 'ASMC_K2_Q'\n"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("a,b\n1,2\n", "not a uuv-sim log"),
        (CONTRACT + "\n1,2,3\n", "malformed row"),
        (CONTRACT + "\n", "the log has no rows"),
    ],
)
def test_plot_bad_input_is_one_line_exit_2(tmp_path: Path, content: str | None,
                                           message: str) -> None:
    f = tmp_path / "x.csv"
    if content is not None:
        f.write_text(content)
    proc = run_cli("uuv-plot", str(f), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert message in proc.stderr


@pytest.mark.parametrize(
    ("prog", "args", "message"),
    [
        ("uuv-sitl", ["--speedup", "-1"], "--speedup must be 0 (lockstep) or a positive factor"),
        ("uuv-sitl", ["--duration", "0"], "--duration must be a positive number"),
        ("uuv-sitl", ["--currents", "x"], "argument --currents: invalid choice"),
        ("uuv-sitl", ["--set", "SITL_LS_TMO=0"], "SITL_LS_TMO: value 0 is out of range"),
        ("uuv-sitl", ["--can-interface", "nonexistent_iface"], "cannot open CAN bus"),
        ("uuv-autopilot", ["--trajectory", "loop"], "argument --trajectory: invalid choice"),
        ("uuv-autopilot", ["--set", "CAN_NODE_AP=200"], "CAN_NODE_AP: value 200 is out of range"),
        ("uuv-autopilot", ["--params", "/nonexistent.parm"], "cannot read parameter file"),
        ("uuv-autopilot", ["--onboard-logs", "/proc/nope/logs", "--no-mavlink"],
         "cannot make the onboard log directory /proc/nope/logs"),
        # after the CAN bus is open: still one line (the bus is shut down, no warning)
        ("uuv-autopilot", ["--mavlink", "udpin:999.1.1.1:5"], "cannot open MAVLink endpoint"),
        ("uuv-autopilot", ["--log", "/proc/nope/x.csv", "--no-mavlink"],
         "cannot write the log"),
        ("uuv-stack", ["--speedup", "fast"], "argument --speedup: invalid float value"),
        ("uuv-stack", ["--log-dir", "/proc/forbidden"], "cannot create --log-dir"),
    ],
)
def test_process_bad_input_is_one_line(prog: str, args: list[str], message: str) -> None:
    proc = run_cli(prog, *args, timeout=30)
    assert proc.returncode in (1, 2)
    assert proc.returncode == (1 if "cannot open CAN bus" in message else 2)
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert message in proc.stderr


def test_stack_runs_both_processes_and_prefixes_output(tmp_path: Path) -> None:
    # lockstep, 3 s: both processes start, the SITL finishes its duration, the stack stops the
    # autopilot and exits 0; logs of both sides land in --log-dir and join on t (300 rows).
    proc = run_cli("uuv-stack", "--speedup", "0", "--duration", "3", "--arm-on-start",
                   "--trajectory", "paper-helix", "--currents", "off",
                   "--log-dir", str(tmp_path), timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "[sitl] uuv-sitl: simulated 3.00 s" in proc.stdout
    assert "[autopilot] uuv-autopilot: stopped after 300 navigation samples" in proc.stdout
    plot = run_cli("uuv-plot", str(tmp_path / "sitl.csv"), str(tmp_path / "autopilot.csv"),
                   "--metrics", "--no-figures")
    assert plot.returncode == 0, plot.stderr
    assert "(300 rows)" in plot.stdout and "reaching time" in plot.stdout
    assert (tmp_path / "can.log").stat().st_size > 100_000  # ~19 frames per step


def test_monte_carlo_runs_csv_and_summary(tmp_path: Path) -> None:
    # 4 runs with seeds 10 ... 13; per-run CSV with the metrics, the seed and parameters; the
    # summary reports median / p95 / worst and the authority fraction.
    csv_path, png = tmp_path / "runs.csv", tmp_path / "runs.png"
    proc = run_cli("uuv-sim", "--runs", "4", "--seed", "10", "--duration", "25", "--runs-csv",
                   str(csv_path), "--runs-plot", str(png))
    assert proc.returncode == 0, proc.stderr
    lines = csv_path.read_text().splitlines()
    assert lines[0].startswith("seed,rmse_pos,max_pos_err,") and "CUR_SIGMA" in lines[0]
    assert [int(r.split(",")[0]) for r in lines[1:]] == [10, 11, 12, 13]
    assert "4 runs, seeds 10 ... 13" in proc.stdout and "median" in proc.stdout
    assert "exceeded thrust authority" in proc.stdout
    assert png.read_bytes()[:4] == b"\x89PNG"
    bad = run_cli("uuv-sim", "--runs", "0")
    assert bad.returncode == 2 and "--runs must be at least 1" in bad.stderr


def test_monte_carlo_on_sensors_rows_are_the_single_runs(tmp_path: Path) -> None:
    # --runs with NAV_SOURCE 1 flies each seed on the simulated sensors, one after the other
    # (sim_cli.run_batch_on_sensors): the row of seed 8 in a batch of seeds 7 and 8 is the same
    # line of the runs CSV as a batch of seed 8 alone (repr-exact floats): nothing of seed 7's
    # run (its sensors, its filter) leaks into the next one.
    def rows(first: int, n: int, name: str) -> list[str]:
        out = tmp_path / name
        proc = run_cli("uuv-sim", "--runs", str(n), "--seed", str(first), "--duration", "3",
                       "--integrator", "rk4", "--set", "NAV_SOURCE=1", "--quiet",
                       "--runs-csv", str(out))
        assert proc.returncode == 0, proc.stderr
        lines = out.read_text().splitlines()
        assert lines[0].startswith("seed,rmse_pos,") and "NAV_SOURCE" in lines[0]
        return lines[1:]

    both, alone = rows(7, 2, "both.csv"), rows(8, 1, "alone.csv")
    assert [r.split(",")[0] for r in both] == ["7", "8"]
    assert both[1] == alone[0]
    assert both[0].split(",")[1] != both[1].split(",")[1]  # two seeds, two currents


CAMPAIGN = """
duration = 4.0
[seeds]
first = 3
count = 3
[grid]
CUR_KAPPA = [0.3, 0.6]
ASMC_K2_X = [0.8, 1.6]
"""


def test_campaign_grid_is_resumable(tmp_path: Path) -> None:
    # 2 x 2 grid x 3 seeds = 12 runs. Interrupted after 2 cases (--max-cases), then started
    # again: the 2 finished cases are skipped, the other 2 run, and runs.csv ends with 12 rows,
    # each case once, seeds 3, 4, 5 in each.
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    out = tmp_path / "out"
    first = run_cli("uuv-campaign", str(f), "--out", str(out), "--max-cases", "2")
    assert first.returncode == 0, first.stderr
    assert "4 cases x 3 seeds; 0 already finished, 4 to run" in first.stdout
    again = run_cli("uuv-campaign", str(f), "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "2 already finished, 2 to run" in again.stdout
    import csv

    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12
    by_case: dict[str, list[int]] = {}
    for r in rows:
        by_case.setdefault(r["case"], []).append(int(r["seed"]))
    assert len(by_case) == 4 and all(sorted(v) == [3, 4, 5] for v in by_case.values())
    assert "12 runs" in (out / "summary.txt").read_text()
    # a grid value out of range is refused before anything runs
    f.write_text(CAMPAIGN.replace("[0.8, 1.6]", "[0.8, 1e9]"))
    bad = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "o2"))
    assert bad.returncode == 2 and "ASMC_K2_X: value 1e+09 is out of range" in bad.stderr


def test_campaign_compares_controllers(tmp_path: Path) -> None:
    # grid.controller: the printed ANTSMC against the PID baseline, 2 seeds each, both in the
    # compiled kernel. Every row is the single run of its seed and controller: a campaign's
    # batch and simulate() run the same compiled step (tests/test_numerics.py), and the CSV
    # keeps repr-exact floats.
    import csv
    import json

    f = tmp_path / "c.toml"
    f.write_text('duration = 6.0\n[seeds]\nfirst = 7\ncount = 2\n'
                 '[grid]\ncontroller = ["antsmc", "pid"]\n')
    out = tmp_path / "out"
    r = run_cli("uuv-campaign", str(f), "--out", str(out))
    assert r.returncode == 0, r.stderr
    with open(out / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    for row in rows:
        controller = json.loads(row["case"])["controller"]
        p = ParamSet({"SIM_SEED": int(row["seed"])})
        sim = simulate(p, 6.0, controller)
        m = compute_metrics(config.vehicle_model(p), sim.t, sim.eta, sim.eta_d, sim.thrust,
                            sim.saturated, sim.s, sim.vc_ned)
        assert float(row["rmse_pos"]) == pytest.approx(m.rmse_pos, rel=1e-12), controller
        assert float(row["mean_sq_thrust"]) == pytest.approx(m.mean_sq_thrust, rel=1e-9)
    # PID and ANTSMC differ: the case is not ignored
    by = {json.loads(row["case"])["controller"]: float(row["rmse_pos"]) for row in rows
          if row["seed"] == "7"}
    assert by["pid"] != pytest.approx(by["antsmc"], rel=0.01)
    # an unknown controller, or a controller in [random], is refused before anything runs
    f.write_text('[grid]\ncontroller = ["lqr"]\n')
    bad = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "o2"))
    assert bad.returncode == 2 and "controller 'lqr' is not one of antsmc, pid" in bad.stderr
    f.write_text('[random]\nn = 2\ncontroller = ["antsmc", "pid"]\n')
    bad = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "o3"))
    assert bad.returncode == 2 and "chosen in [grid]" in bad.stderr
    # parameters uuv-sim refuses are refused here too (the heading rule needs the observer)
    f.write_text('[grid]\nGUID_CUR_HDG = [1]\n')
    bad = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "o4"))
    assert bad.returncode == 2 and "GUID_CUR_HDG 1 needs the disturbance observer" in bad.stderr


def test_campaign_on_a_local_dask_cluster_gives_the_local_results(tmp_path: Path) -> None:
    # The same 2 x 2 grid on a two-worker Dask cluster (127.0.0.1) and locally: identical
    # per-run rows (same batch computation per case; only the order of cases may differ).
    pytest.importorskip("distributed")
    import csv

    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    local = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "local"))
    dask = run_cli("uuv-campaign", str(f), "--out", str(tmp_path / "dask"), "--dask", "local",
                   timeout=180)
    assert local.returncode == 0 and dask.returncode == 0, dask.stderr[-2000:]

    def rows(d: str) -> list[tuple[str, ...]]:
        with open(tmp_path / d / "runs.csv", newline="") as fh:
            return sorted(tuple(r.values()) for r in csv.DictReader(fh))

    assert len(rows("local")) == 12 and rows("dask") == rows("local")
