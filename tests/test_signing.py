"""MAVLink 2 signing on the running autopilot: set up only from a secure link, key kept
private, unsigned / badly signed / replayed messages refused, state across a restart, and
MAVProxy's `signing setup` against it."""

from __future__ import annotations

import hashlib
import json
import stat
import time

import pytest

from autopilot.links.mavlink.endpoints import mavlink as m
from autopilot.links.mavlink.signing import now_timestamp
from tests.mavclient import Gcs, free_udp_port, mavutil
from tests.processes import BIN

ml = mavutil.mavlink
KEY = hashlib.sha256(b"correct horse battery staple").digest()


def read_param(gcs: Gcs, name: bytes, timeout: float = 3.0) -> float:
    while (old := gcs.c.recv_match(blocking=False)) is not None:  # older PARAM_VALUEs
        if old.get_type() == "STATUSTEXT":
            gcs._text(old)
    gcs.mav.param_request_read_send(1, 1, name, -1)
    return float(gcs.recv("PARAM_VALUE", timeout,
                          cond=lambda x: x.param_id == name.decode()).param_value)


def signed_gcs(port: int, link_id: int = 1) -> Gcs:
    g = Gcs(port, sysid=250)
    g.c.setup_signing(KEY, sign_outgoing=True, link_id=link_id)
    return g


def test_signing_end_to_end(stack) -> None:
    s, gcs = stack(sitl=False)
    s.ap.stop()  # type: ignore[union-attr]
    secure_port = free_udp_port()
    tlog = s.tmp / "flight.tlog"
    s.start_autopilot("--mavlink-secure", f"udpin:127.0.0.1:{secure_port}", "--tlog", str(tlog))
    gcs.connect()
    # not from an ordinary link
    gcs.mav.setup_signing_send(1, 1, list(KEY), now_timestamp())
    gcs.wait_text("SETUP_SIGNING refused: not a secure link")
    assert read_param(gcs, b"MIS_SPEED") == pytest.approx(0.5)  # still unsigned, still served
    # from the secure link (here: a cable would be; the test uses a second UDP port)
    cable = Gcs(secure_port, sysid=251)
    cable.connect()
    cable.mav.setup_signing_send(1, 1, list(KEY), now_timestamp())
    cable.wait_text("Signing on")
    key_file = s.tmp / "signing.json"  # next to the mission file (--mission-file in s.tmp)
    assert stat.S_IMODE(key_file.stat().st_mode) == 0o600
    assert json.loads(key_file.read_text())["secret_key"] == KEY.hex()
    assert KEY.hex() not in s.ap.output and KEY not in tlog.read_bytes()  # type: ignore[union-attr]
    # an unsigned PARAM_SET on the ordinary link: refused (the value does not change)
    gcs.mav.param_set_send(1, 1, b"MIS_SPEED", 0.2, ml.MAV_PARAM_TYPE_REAL32)
    time.sleep(0.5)
    assert read_param(cable, b"MIS_SPEED") == pytest.approx(0.5)
    cable.wait_text("unsigned or badly signed messages refused", 8)
    # a signed ground station on the same ordinary link: accepted
    good = signed_gcs(s.port)
    good.connect()
    good.mav.param_set_send(1, 1, b"MIS_SPEED", 0.3, ml.MAV_PARAM_TYPE_REAL32)
    assert good.recv("PARAM_VALUE", 3, cond=lambda x: x.param_id == "MIS_SPEED"
                     ).param_value == pytest.approx(0.3)
    # replay: a signed packet sent twice is taken once
    enc = m.MAVLink(None, srcSystem=252, srcComponent=190)
    enc.signing.secret_key, enc.signing.sign_outgoing = KEY, True
    enc.signing.link_id, enc.signing.timestamp = 7, now_timestamp()
    first = bytes(m.MAVLink_param_set_message(1, 1, b"MIS_SPEED", 0.31, 9).pack(enc))
    second = bytes(m.MAVLink_param_set_message(1, 1, b"MIS_SPEED", 0.32, 9).pack(enc))
    bad = bytearray(m.MAVLink_param_set_message(1, 1, b"MIS_SPEED", 0.33, 9).pack(enc))
    bad[-1] ^= 0xFF  # a corrupted signature
    old = m.MAVLink(None, srcSystem=253, srcComponent=190)  # a new stream, 2 minutes old
    old.signing.secret_key, old.signing.sign_outgoing = KEY, True
    old.signing.link_id, old.signing.timestamp = 9, now_timestamp() - 120 * 100_000
    stale = bytes(m.MAVLink_param_set_message(1, 1, b"MIS_SPEED", 0.34, 9).pack(old))
    for data, expect in ((first, 0.31), (second, 0.32), (first, 0.32), (bytes(bad), 0.32),
                         (stale, 0.32)):
        good.c.port.sendto(data, ("127.0.0.1", s.port))
        time.sleep(0.3)
        assert read_param(good, b"MIS_SPEED") == pytest.approx(expect, abs=1e-6)
    # a restart keeps the key and a timestamp no older than the last one sent
    stamp_before = json.loads(key_file.read_text())["timestamp"]
    s.ap.stop()  # type: ignore[union-attr]
    assert json.loads(key_file.read_text())["timestamp"] >= stamp_before
    s.start_autopilot("--mavlink-secure", f"udpin:127.0.0.1:{secure_port}")
    s.ap.wait_for("signing on (key from the state directory)")  # type: ignore[union-attr]
    good.connect()
    assert read_param(good, b"MIS_SPEED") == pytest.approx(0.32, abs=1e-6)
    gcs.mav.param_set_send(1, 1, b"MIS_SPEED", 0.2, ml.MAV_PARAM_TYPE_REAL32)  # unsigned
    time.sleep(0.5)
    assert read_param(good, b"MIS_SPEED") == pytest.approx(0.32, abs=1e-6)
    # an all-zero key from the secure link turns it off
    cable.mav.setup_signing_send(1, 1, [0] * 32, 0)
    cable.wait_text("Signing off")
    assert not key_file.exists()
    for g in (cable, good):
        g.close()


def test_mavproxy_signing_setup(stack, tmp_path) -> None:
    pexpect = pytest.importorskip("pexpect")
    s, gcs = stack(sitl=False)
    s.ap.stop()  # type: ignore[union-attr]
    secure_port = free_udp_port()
    s.start_autopilot("--mavlink-secure", f"udpin:127.0.0.1:{secure_port}")
    gcs.connect()

    def mavproxy(port: int) -> object:
        child = pexpect.spawn(str(BIN / "mavproxy.py"), [
            f"--master=udpout:127.0.0.1:{port}", "--nowait", "--source-system=249",
            "--default-modules=signing,param,misc"], encoding="utf-8", timeout=30,
            cwd=str(tmp_path))
        child.expect("MANUAL>")
        return child

    child = mavproxy(secure_port)
    try:
        child.sendline("signing setup hunter2")  # type: ignore[attr-defined]
        child.expect("Sent secret_key")  # type: ignore[attr-defined]
        child.expect("Signing on")  # type: ignore[attr-defined]
    finally:
        child.sendline("exit")  # type: ignore[attr-defined]
        child.close(force=True)  # type: ignore[attr-defined]
    key_file = s.tmp / "signing.json"
    assert json.loads(key_file.read_text())["secret_key"] == \
        hashlib.sha256(b"hunter2").digest().hex()  # MAVProxy's passphrase -> key
    # MAVProxy on the ordinary link with the same passphrase: its signed PARAM_SET works
    child = mavproxy(s.port)
    try:
        child.sendline("signing key hunter2")  # type: ignore[attr-defined]
        child.expect("Setup signing key")  # type: ignore[attr-defined]
        child.sendline("param fetch")  # type: ignore[attr-defined]
        child.expect(r"Received \d+ parameters")  # type: ignore[attr-defined]
        child.sendline("param set MIS_SPEED 0.35")  # type: ignore[attr-defined]
        time.sleep(1.0)
        child.sendline("param show MIS_SPEED")  # type: ignore[attr-defined]
        # the value as the vehicle sent it back (float32 of 0.35), not the typed command
        child.expect(r"MIS_SPEED\s+0\.3499")  # type: ignore[attr-defined]
    finally:
        child.sendline("exit")  # type: ignore[attr-defined]
        child.close(force=True)  # type: ignore[attr-defined]
    assert "MIS_SPEED" in s.param_file.read_text()
