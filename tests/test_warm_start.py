"""The compiled control step on the vehicle (docs/numerics.md): compiled (or loaded from the
cache) before the autopilot reports ready, the cache where a read-only install can write it,
and the same commands without numba (NUMBA_DISABLE_JIT=1, and numba not installed)."""

from __future__ import annotations

import os
import signal
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from autopilot.links.csv_log import read_csv
from tests.mavclient import free_udp_port
from tests.processes import Proc

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def procs() -> Iterator[list[Proc]]:
    started: list[Proc] = []
    yield started
    for p in started:
        p.kill()


def test_unit_file_puts_the_cache_where_user_uuv_can_write() -> None:
    lines = (ROOT / "tools" / "systemd" / "uuv-autopilot.service").read_text().splitlines()
    assert "Environment=NUMBA_CACHE_DIR=/var/cache/uuv-autopilot" in lines
    assert "CacheDirectory=uuv-autopilot" in lines  # systemd makes it, owned by User=uuv
    start = [x for x in lines if x.startswith("TimeoutStartSec=")]
    assert start and float(start[0].split("=")[1]) >= 120  # a first start compiles


def test_compiled_before_ready_and_the_first_heartbeat(tmp_path: Path, procs: list[Proc],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    # a cold cache (a fresh install): the control step is compiled before READY=1 and before
    # the first HEARTBEAT, so the first navigation sample finds machine code
    cache = tmp_path / "cache"
    notify = tmp_path / "notify"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(notify))
    sock.settimeout(180)
    port = free_udp_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    monkeypatch.setenv("NOTIFY_SOCKET", str(notify))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(cache))
    try:
        ap = Proc("uuv-autopilot", "--param-file", "none", "--mission-file", "none",
                  "--mavlink", f"udpout:127.0.0.1:{port}")
        procs.append(ap)
        assert sock.recv(64) == b"READY=1"
        compiled = sorted(p.name for p in cache.rglob("*.nbi"))
        assert any("control_step" in n for n in compiled), compiled
        assert any("mix_only" in n for n in compiled), compiled
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
        assert hb is not None and hb.get_srcSystem() == 1
        assert hb.system_status == mavutil.mavlink.MAV_STATE_UNINIT  # no navigation yet
        assert ap.stop(signal.SIGTERM) == 0
    finally:
        sock.close()
        gcs.close()


def run_pair(procs: list[Proc], tmp: Path, name: str, monkeypatch: pytest.MonkeyPatch,
             interpreted: bool, numba_absent: Path | None = None) -> dict[str, np.ndarray]:
    """The autopilot (compiled, or as Python: NUMBA_DISABLE_JIT, or with ``numba_absent`` a
    directory whose ``numba`` package refuses to import, first on its PYTHONPATH) against the
    compiled lockstep plant; the autopilot's log."""
    if interpreted:
        monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    path = os.environ.get("PYTHONPATH")
    if numba_absent is not None:
        monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
            [str(numba_absent), *([path] if path else [])]))
    ap = Proc("uuv-autopilot", "--arm-on-start", "--trajectory", "paper-helix", "--no-mavlink",
              "--param-file", "none", "--mission-file", "none", "--log", str(tmp / name))
    procs.append(ap)
    ap.wait_for("uuv-autopilot: node 10", timeout=60)
    monkeypatch.delenv("NUMBA_DISABLE_JIT", raising=False)  # the plant: compiled either way
    if path is None:
        monkeypatch.delenv("PYTHONPATH", raising=False)
    else:
        monkeypatch.setenv("PYTHONPATH", path)
    s = Proc("uuv-sitl", "--speedup", "0", "--duration", "5", "--currents", "paper", "--seed",
             "3")
    procs.append(s)
    assert s.wait(120) == 0, s.output
    assert "lockstep misses 0" in s.output, s.output
    assert ap.stop() == 0, ap.output
    time.sleep(0.1)
    return dict(read_csv(tmp / name))


def test_without_numba_the_autopilot_sends_the_same_commands(
        tmp_path: Path, procs: list[Proc], monkeypatch: pytest.MonkeyPatch) -> None:
    # The autopilot's control step run as plain Python (as where numba is not installed)
    # against the same lockstep plant: every logged row, the commands included, is the same
    # as the compiled autopilot's (5 s of the paper's currents, seed 3, saturating).
    a = run_pair(procs, tmp_path, "compiled.csv", monkeypatch, interpreted=False)
    b = run_pair(procs, tmp_path, "python.csv", monkeypatch, interpreted=True)
    assert a.keys() == b.keys() and a["t"].size == 500
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_where_numba_is_not_installed_the_autopilot_sends_the_same_commands(
        tmp_path: Path, procs: list[Proc], monkeypatch: pytest.MonkeyPatch) -> None:
    # numba absent, not only disabled: ``import numba`` raises ImportError in the autopilot
    # (a package of that name first on the path, which records that it was asked for), so
    # jit.py's fallback runs the plain functions. Same rows as the compiled autopilot's.
    blocked = tmp_path / "no-numba"
    (blocked / "numba").mkdir(parents=True)
    asked = blocked / "asked"
    (blocked / "numba" / "__init__.py").write_text(
        f"open({str(asked)!r}, 'a').close()\n"
        "raise ImportError('numba is not installed here')\n")
    a = run_pair(procs, tmp_path, "compiled.csv", monkeypatch, interpreted=False)
    b = run_pair(procs, tmp_path, "absent.csv", monkeypatch, interpreted=False,
                 numba_absent=blocked)
    assert asked.exists()  # the autopilot did try numba, and ran without it
    assert a.keys() == b.keys() and a["t"].size == 500
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
