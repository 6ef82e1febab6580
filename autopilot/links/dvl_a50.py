"""A client of the Water Linked DVL-A50's TCP JSON API: velocity reports -> DvlSample.

Protocol (Water Linked, "DVL A50/A125 TCP JSON API", json_v3.1/json_v3.2; the A50 serves it on
TCP port 16171): newline-delimited JSON objects. A velocity report (``"type": "velocity"``) has
``time`` (ms since the last report), ``vx, vy, vz`` (m/s, DVL frame x forward, y right,
z down), ``fom`` (m/s), ``covariance`` (3x3, (m/s)^2), ``altitude`` (m), ``transducers``,
``velocity_valid``, ``status``, ``time_of_validity`` and ``time_of_transmission`` (Unix us),
``tracking_mode``, ``format``, ``type``. Responses (``"type": "response"``) answer commands
(``{"command": "get_config"}`` ...); dead-reckoning reports are ``"type": "position_local"``.

``parse_velocity`` turns one line into a DvlSample or a Rejection with its reason:
malformed JSON; a field missing or of the wrong type; ``velocity_valid`` false (no bottom
lock); velocity exactly (0, 0, 0) while marked valid (the A50's known fault, ArduPilot PR
28548: a real measurement is never exactly zero on all three axes, its noise is ~1e-4 m/s even
at rest); non-finite values; a speed beyond 5 m/s (the A50 measures up to 2 m/s); a covariance
that is not a symmetric 3x3 with a positive diagonal; an altitude not positive; a water-track
report (``velocity_water``, not over the bottom); a time of validity not after the previous.

Time: ``time_of_validity`` is the DVL's clock (Unix us; the A50 syncs it by NTP). The client
maps it to the caller's clock (``clock()``, the base of the estimator's t) with an offset
estimated from ``time_of_transmission`` and the arrival time on ``clock()``: over the last
``OFFSET_WINDOW`` reports, the largest (transmission - arrival) is the one with the least
transport delay, the best estimate of the clocks' offset (as a time-sync filter does); or a
fixed ``offset`` given by the caller.

``DvlA50Client`` runs the connection in a thread: it connects, reads lines, and on a drop or a
refused connection waits ``retry`` seconds (wall clock) and connects again, counting
reconnects (each connection starts the clock mapping afresh: a restarted DVL may have
restarted its clock); samples and rejections wait in a queue for ``take()``. Commands go
with ``send_command``; the last response is kept.
"""

from __future__ import annotations

import collections
import json
import math
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from autopilot.vehicle.sensor_input import DvlSample, Rejection

SPEED_MAX = 5.0  # m/s
OFFSET_WINDOW = 50
MAX_LINE = 1 << 20

_NUMBER = (int, float)


def _num(d: dict[str, Any], name: str) -> float:
    v = d[name]
    if isinstance(v, bool) or not isinstance(v, _NUMBER):
        raise TypeError(name)
    return float(v)


class DvlTimeMap:
    """DVL clock (Unix s) -> the caller's clock, by the least-delay offset of recent reports."""

    def __init__(self, fixed_offset: float | None = None) -> None:
        self.fixed = fixed_offset
        self._recent: collections.deque[float] = collections.deque(maxlen=OFFSET_WINDOW)

    def observe(self, t_transmission: float, t_arrival: float) -> None:
        self._recent.append(t_transmission - t_arrival)

    @property
    def offset(self) -> float | None:
        if self.fixed is not None:
            return self.fixed
        return max(self._recent) if self._recent else None

    def local(self, t_dvl: float) -> float:
        off = self.offset
        return t_dvl - (0.0 if off is None else off)


def parse_velocity(line: bytes | str, time_map: DvlTimeMap, t_arrival: float,
                   last_tov: float | None = None) -> DvlSample | Rejection | dict[str, Any]:
    """One line: a DvlSample, a Rejection, or (for responses and other reports) the object."""
    try:
        d = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return Rejection("dvl", "malformed JSON line")
    if not isinstance(d, dict):
        return Rejection("dvl", "a JSON line that is not an object")
    kind = d.get("type")
    if kind == "velocity_water":
        return Rejection("dvl", "water-track report (velocity over the water, not the bottom)")
    if kind != "velocity":
        return d
    try:
        v = np.array([_num(d, "vx"), _num(d, "vy"), _num(d, "vz")])
        fom, altitude = _num(d, "fom"), _num(d, "altitude")
        tov, tot = _num(d, "time_of_validity") * 1e-6, _num(d, "time_of_transmission") * 1e-6
        valid = d["velocity_valid"]
        cov_raw = d["covariance"]
        if not isinstance(valid, bool):
            raise TypeError("velocity_valid")
    except KeyError as exc:
        return Rejection("dvl", f"velocity report without {exc.args[0]}")
    except TypeError as exc:
        return Rejection("dvl", f"velocity report with a malformed {exc.args[0]}")
    try:
        cov = np.array(cov_raw, dtype=float)
    except (TypeError, ValueError):
        return Rejection("dvl", "velocity report with a malformed covariance")
    if math.isfinite(tot) and math.isfinite(t_arrival):
        time_map.observe(tot, t_arrival)
    if not valid:
        return Rejection("dvl", "velocity_valid false (no bottom lock)")
    if not (np.all(np.isfinite(v)) and math.isfinite(fom) and math.isfinite(altitude)
            and math.isfinite(tov)):
        return Rejection("dvl", "non-finite velocity, figure of merit, altitude or time")
    if not v.any():
        return Rejection("dvl", "(0, 0, 0) velocity marked valid (the A50's known fault)")
    if float(np.linalg.norm(v)) > SPEED_MAX:
        return Rejection("dvl", f"speed beyond {SPEED_MAX:g} m/s")
    if (cov.shape != (3, 3) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T)
            or not np.all(np.diag(cov) > 0)):
        return Rejection("dvl", "covariance not a symmetric 3x3 with a positive diagonal")
    if altitude <= 0 or fom < 0:
        return Rejection("dvl", "altitude not positive or figure of merit negative")
    t = time_map.local(tov)
    if last_tov is not None and t <= last_tov:
        return Rejection("dvl", "time of validity not after the previous report's")
    return DvlSample(t, v, cov, altitude, fom)


class DvlA50Client:
    def __init__(self, host: str, port: int, clock: Callable[[], float] = time.time,
                 offset: float | None = None, retry: float = 0.5,
                 connect_timeout: float = 2.0, silence_timeout: float = 5.0) -> None:
        self.host, self.port = host, port
        self.clock = clock
        self.time_map = DvlTimeMap(offset)
        self.retry = retry
        self.connect_timeout = connect_timeout
        self.silence_timeout = silence_timeout  # s without a byte: reconnect
        self.connected = False
        self.connects = 0
        self.drops = 0
        self.lines = 0
        self.last_response: dict[str, Any] | None = None
        self.last_error = ""
        self._queue: collections.deque[DvlSample | Rejection] = collections.deque(maxlen=10000)
        self._last_tov: float | None = None
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="dvl-a50", daemon=True)

    def start(self) -> DvlA50Client:
        self._thread.start()
        return self

    def take(self) -> list[DvlSample | Rejection]:
        """Samples and rejections since the last call, oldest first."""
        out = []
        while self._queue:
            out.append(self._queue.popleft())
        return out

    def send_command(self, command: dict[str, Any]) -> bool:
        with self._lock:
            sock = self._sock
        if sock is None:
            return False
        try:
            sock.sendall((json.dumps(command) + "\n").encode())
        except OSError:
            return False
        return True

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            if self._sock is not None:
                try:
                    self._sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
        if self._thread.is_alive():
            self._thread.join(timeout=5)

    def feed(self, line: bytes) -> None:
        """Handle one received line (the thread's work; callable directly in tests)."""
        self.lines += 1
        r = parse_velocity(line, self.time_map, self.clock(), self._last_tov)
        if isinstance(r, DvlSample):
            self._last_tov = r.t
            self._queue.append(r)
        elif isinstance(r, Rejection):
            self._queue.append(r)
        elif r.get("type") == "response":
            self.last_response = r

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                sock = socket.create_connection((self.host, self.port), self.connect_timeout)
            except OSError as exc:
                self.last_error = f"cannot connect to the DVL at {self.host}:{self.port}: " \
                                  f"{exc.strerror or exc}"
                self._stop.wait(self.retry)
                continue
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(0.5)
            with self._lock:
                self._sock = sock
            # a new connection is a new session: a restarted DVL may have restarted its clock,
            # so the offset and the "time advances" check start afresh
            self.time_map = DvlTimeMap(self.time_map.fixed)
            self._last_tov = None
            self.connected = True
            self.connects += 1
            try:
                self._read(sock)
            finally:
                self.connected = False
                with self._lock:
                    self._sock = None
                sock.close()
            if not self._stop.is_set():
                self.drops += 1
                self._stop.wait(self.retry)

    def _read(self, sock: socket.socket) -> None:
        buf = b""
        heard = time.monotonic()
        while not self._stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                if time.monotonic() - heard > self.silence_timeout:
                    # an A50 reports several times a second, locked or not: a connection this
                    # quiet is half-open (a cut tether, a DVL rebooted behind a switch)
                    self.last_error = f"DVL silent for {self.silence_timeout:g} s: reconnecting"
                    return
                continue
            except OSError as exc:
                self.last_error = f"DVL connection lost: {exc.strerror or exc}"
                return
            heard = time.monotonic()
            if not data:
                self.last_error = "DVL closed the connection"
                return
            buf += data
            *lines, buf = buf.split(b"\n")
            for line in lines:
                if line.strip():
                    self.feed(line)
            if len(buf) > MAX_LINE:
                self._queue.append(Rejection("dvl", "line longer than 1 MB"))
                buf = b""
