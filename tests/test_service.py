"""Running as a service: the systemd notify protocol from the real process (READY=1, watchdog
pings from the control loop), and the shipped unit file."""

from __future__ import annotations

import configparser
import signal
import socket
import time
from pathlib import Path

import pytest

from tests.processes import Proc

ROOT = Path(__file__).resolve().parents[1]


def test_ready_and_watchdog_pings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "notify"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(10)
    monkeypatch.setenv("NOTIFY_SOCKET", str(path))
    monkeypatch.setenv("WATCHDOG_USEC", "400000")  # WatchdogSec=0.4: a ping every 0.2 s
    ap = Proc("uuv-autopilot", "--no-mavlink", "--param-file", "none", "--mission-file", "none")
    try:
        assert sock.recv(64) == b"READY=1"
        stamps = []
        while len(stamps) < 6:
            assert sock.recv(64) == b"WATCHDOG=1"
            stamps.append(time.monotonic())
        gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        # half the watchdog interval, from the loop (which blocks at most POLL = 5 ms)
        assert all(0.15 < g < 0.3 for g in gaps), gaps
    finally:
        ap.stop(signal.SIGTERM)
        sock.close()
    assert ap.p.returncode == 0


def test_unit_file_restarts_on_failure_with_a_watchdog() -> None:
    unit = configparser.ConfigParser(strict=False, interpolation=None)
    unit.read(ROOT / "tools" / "systemd" / "uuv-autopilot.service")
    svc = unit["Service"]
    assert svc["Type"] == "notify" and svc["Restart"] == "on-failure"
    assert float(svc["WatchdogSec"]) > 0
    assert "--can-interface socketcan --can-channel can0" in " ".join(svc["ExecStart"].split())
