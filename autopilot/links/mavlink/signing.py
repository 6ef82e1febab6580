"""MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html), vehicle side.

* The key arrives in SETUP_SIGNING, accepted only on an endpoint started as secure
  (``uuv-autopilot --mavlink-secure URL``: a cable, or a link you trust); on any other link
  it is refused with a STATUSTEXT. An all-zero key turns signing off.
* The key is kept in the state directory (``signing.json``, mode 0600, atomic writes), with the
  signing timestamp, saved every 10 s and at exit, so a restart never reuses a timestamp. The
  key is never printed, logged, or written to the .tlog (SETUP_SIGNING is left out of it).
* With a key, every outgoing message is signed, and an incoming message is accepted only with
  a valid signature and a timestamp newer than the last one of its stream (link id, system,
  component), or for a new stream not more than a minute older than ours: replays are
  refused. Unsigned or badly signed: refused, except RADIO_STATUS (radios cannot sign) and on
  secure endpoints.
* Verification is ours, not pymavlink's ``check_signature``: that one records a stream's
  timestamp before it checks the signature, so one forged packet with a far-future timestamp
  would lock the real sender out. Here the signature is checked first.
"""

from __future__ import annotations

import hashlib
import json
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

from autopilot.links.atomic_file import write_atomic
from autopilot.links.mavlink.endpoints import Endpoints
from autopilot.links.mavlink.endpoints import Origin as Sender
from autopilot.links.mavlink.endpoints import mavlink as m

EPOCH_2015 = 1420070400  # 2015-01-01T00:00:00Z, the signing timestamp's zero
SAVE_PERIOD = 10.0  # s wall
REPORT_PERIOD = 5.0  # s wall between "rejected" STATUSTEXTs


def now_timestamp() -> int:
    """The signing timestamp for now: 10 microsecond units since 2015-01-01 UTC."""
    return int((time.time() - EPOCH_2015) * 100_000)


def _verify(mav: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Signature first, then the timestamp rules (replaces MAVLink.check_signature)."""
    sig = mav.signing
    digest = hashlib.sha256(sig.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    link_id = msgbuf[-13]
    tlow, thigh = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    stamp = tlow + (thigh << 32)
    key = (link_id, src_system, src_component)
    last = sig.stream_timestamps.get(key)
    if last is not None and stamp <= last:
        return False  # a replay, or out of order
    if last is None and stamp + 60 * 100_000 < sig.timestamp:
        return False  # a new stream more than a minute in the past
    sig.stream_timestamps[key] = stamp
    sig.timestamp = max(sig.timestamp, stamp)
    return True


class Signing:
    def __init__(self, ep: Endpoints, secure: set[int], key_file: Path | None,
                 statustext: Callable[..., None], say: Callable[[str], None]) -> None:
        self.ep = ep
        self.secure = secure
        self.key_file = key_file
        self.statustext = statustext
        self.say = say
        self.key: bytes | None = None
        self._next_save = 0.0
        self._next_report = 0.0
        self._rejected_said = 0
        for i, conn in enumerate(ep.conns):
            conn.mav.check_signature = types.MethodType(_verify, conn.mav)
            conn.mav.signing.allow_unsigned_callback = self._allow(i in secure)
        if key_file is not None and key_file.exists():
            try:
                doc = json.loads(key_file.read_text(encoding="utf-8"))
                key, stamp = bytes.fromhex(doc["secret_key"]), int(doc["timestamp"])
                if len(key) != 32:
                    raise ValueError("not 32 bytes")
            except (OSError, ValueError, KeyError, TypeError) as exc:
                say(f"signing key file {key_file} unreadable ({type(exc).__name__}): signing "
                    "stays off until SETUP_SIGNING")
            else:
                self.enable(key, stamp)
                say("signing on (key from the state directory)")

    @staticmethod
    def _allow(secure: bool) -> Callable[[Any, int], bool]:
        def allow(mav: Any, msg_id: int) -> bool:
            return secure or msg_id == m.MAVLINK_MSG_ID_RADIO_STATUS
        return allow

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def enable(self, key: bytes, timestamp: int) -> None:
        self.key = key
        stamp = max(timestamp, now_timestamp())
        for mav in [c.mav for c in self.ep.conns] + [self.ep.mav]:
            mav.signing.secret_key = key
            mav.signing.timestamp = max(mav.signing.timestamp, stamp)
            mav.signing.stream_timestamps = {}
        self.ep.mav.signing.sign_outgoing = True

    def disable(self) -> None:
        self.key = None
        for mav in [c.mav for c in self.ep.conns] + [self.ep.mav]:
            mav.signing.secret_key = None
        self.ep.mav.signing.sign_outgoing = False
        if self.key_file is not None:
            self.key_file.unlink(missing_ok=True)

    def save(self) -> None:
        if self.key is None or self.key_file is None:
            return
        doc = {"secret_key": self.key.hex(), "timestamp": self.ep.mav.signing.timestamp}
        try:
            write_atomic(self.key_file, json.dumps(doc) + "\n", mode=0o600)
        except OSError as exc:
            self.say(f"cannot save the signing state to {self.key_file}: {exc.strerror}")

    def on_setup_signing(self, msg: Any, sender: Sender) -> None:
        if sender.endpoint not in self.secure:
            self.statustext("SETUP_SIGNING refused: not a secure link (--mavlink-secure)",
                            m.MAV_SEVERITY_WARNING, sender)
            return
        key = bytes(msg.secret_key)
        if key == bytes(32):
            self.disable()
            self.statustext("Signing off", m.MAV_SEVERITY_NOTICE)
            return
        self.enable(key, int(msg.initial_timestamp))
        self.save()
        self.statustext("Signing on: unsigned messages are refused from now on",
                        m.MAV_SEVERITY_NOTICE)

    def rejected(self) -> int:
        return sum(c.mav.signing.reject_count for c in self.ep.conns)

    def service(self, wall: float) -> None:
        if self.key is None:
            return
        if wall >= self._next_save:
            self._next_save = wall + SAVE_PERIOD
            self.save()
        n = self.rejected()
        if n > self._rejected_said and wall >= self._next_report:
            self._next_report = wall + REPORT_PERIOD
            self.statustext(f"Signing: {n - self._rejected_said} unsigned or badly signed "
                            "messages refused", m.MAV_SEVERITY_WARNING)
            self._rejected_said = n
