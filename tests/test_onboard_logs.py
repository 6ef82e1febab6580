"""Onboard logs over MAVLink (issue 17): each run of ``uuv-autopilot --onboard-logs DIR`` is
recorded there, and MAVProxy's ``log list`` / ``log download`` get the files byte for byte."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from autopilot.links.csv_log import read_csv
from autopilot.links.onboard_logs import KEEP_RUNS, OnboardLogs
from tests.conftest import BIN


def test_runs_are_numbered_kept_and_erased(tmp_path: Path) -> None:
    logs = OnboardLogs(tmp_path / "logs")
    for _ in range(KEEP_RUNS + 3):
        tlog, csv = logs.start_run()
        tlog.write_bytes(b"t" * 91)  # 91 bytes: one chunk and one byte
        csv.write_bytes(b"c" * 180)
    entries = logs.entries()
    # the last KEEP_RUNS runs, oldest first, the tlog before the CSV of each run
    assert len(entries) == 2 * KEEP_RUNS
    assert [e.id for e in entries] == list(range(1, 2 * KEEP_RUNS + 1))
    assert entries[0].path.name == "run-0004.tlog" and entries[1].path.name == "run-0004.csv"
    assert entries[-1].path.name == f"run-{KEEP_RUNS + 3:04d}.csv"
    assert (entries[0].size, entries[1].size) == (91, 180)
    assert logs.erase() == 2 * KEEP_RUNS - 2  # the current run's two files stay
    assert [e.path.name for e in logs.entries()] == [f"run-{KEEP_RUNS + 3:04d}.tlog",
                                                     f"run-{KEEP_RUNS + 3:04d}.csv"]


def test_mavproxy_lists_and_downloads_the_onboard_logs(stack, tmp_path: Path, figure) -> None:
    pexpect = pytest.importorskip("pexpect")
    logdir = tmp_path / "onboard"
    s, gcs = stack(speedup=4.0)
    gcs.close()
    assert s.ap is not None
    # run 1: a few seconds of flight data, then a clean stop; run 2 is the one MAVProxy meets
    s.ap.stop()
    s.start_autopilot("--onboard-logs", str(logdir), "--arm-on-start")
    time.sleep(3.0)
    s.ap.stop()
    s.start_autopilot("--onboard-logs", str(logdir))
    first_tlog, first_csv = logdir / "run-0001.tlog", logdir / "run-0001.csv"
    assert first_tlog.stat().st_size > 3000  # 3 s of telemetry at about 2.4 kB/s
    assert read_csv(first_csv)["t"].size > 100  # the controller log of run 1, 100 Hz
    originals = {"one.tlog": first_tlog.read_bytes(), "one.csv": first_csv.read_bytes()}
    child = pexpect.spawn(str(BIN / "mavproxy.py"), [
        f"--master=udpout:127.0.0.1:{s.port}", "--nowait", "--source-system=250",
        "--default-modules=log,mode"], encoding="utf-8", timeout=60, cwd=str(tmp_path))
    try:
        child.expect("MANUAL>")
        child.sendline("log list")
        sizes = {}
        for _ in range(4):  # two runs, a tlog and a CSV each
            child.expect(r"Log (\d+)\s+numLogs (\d+) lastLog (\d+) size (\d+)")
            log_id, num, last, size = map(int, child.match.groups())
            assert num == last == 4
            sizes[log_id] = size
        assert sizes[1] == first_tlog.stat().st_size and sizes[2] == first_csv.stat().st_size
        got = {}
        for log_id, name in ((1, "one.tlog"), (2, "one.csv")):
            t0 = time.monotonic()
            child.sendline(f"log download {log_id} {name}")
            child.expect(r"Finished downloading (\S+) \((\d+) bytes [\d.]+ seconds, "
                         r"[\d.]+ kbyte/sec (\d+) retries\)")
            got[name] = (int(child.match.group(2)), int(child.match.group(3)),
                         time.monotonic() - t0)
        child.sendline("log erase")
        child.expect("Onboard logs erased \\(2 files\\)")
        child.sendline("log list")
        for _ in range(2):
            child.expect(r"Log (\d+)\s+numLogs (\d+)")
            assert int(child.match.group(2)) == 2
    finally:
        child.sendline("exit")
        child.close(force=True)
    for name, data in originals.items():
        assert (tmp_path / name).read_bytes() == data, name  # byte for byte
    assert not first_tlog.exists()  # erased (after the download)
    figure("onboard logs: MAVProxy downloaded " + ", ".join(
        f"{n} {b} bytes in {t:.1f} s ({r} retries)" for n, (b, r, t) in got.items())
        + ", byte for byte")
    assert re.match(r"run-0002\.(tlog|csv)", sorted(p.name for p in logdir.iterdir())[0])
