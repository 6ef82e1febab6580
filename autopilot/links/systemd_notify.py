"""systemd service notifications (sd_notify protocol) without a dependency: READY=1 once the
process serves, WATCHDOG=1 from the main loop at half the watchdog interval, STOPPING=1.

systemd passes NOTIFY_SOCKET (a unix datagram socket, possibly abstract: a leading '@') and,
with WatchdogSec=, WATCHDOG_USEC. Outside systemd both are absent and every call is a no-op.
Because the ping comes from the control loop itself, a hung loop stops the pings and systemd
restarts the process (Restart=on-failure with WatchdogSec=).
"""

from __future__ import annotations

import os
import socket


class SystemdNotifier:
    def __init__(self) -> None:
        addr = os.environ.get("NOTIFY_SOCKET", "")
        self._addr = "\0" + addr[1:] if addr.startswith("@") else addr
        usec = os.environ.get("WATCHDOG_USEC", "")
        pid = os.environ.get("WATCHDOG_PID", "")
        ours = not pid or pid == str(os.getpid())
        self.watchdog_period = int(usec) / 2e6 if usec.isdigit() and ours else None
        self._next = 0.0
        self._sock: socket.socket | None = None
        if self._addr:
            try:
                self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            except OSError:
                self._sock = None

    @property
    def active(self) -> bool:
        return self._sock is not None

    def notify(self, state: str) -> None:
        if self._sock is not None:
            try:
                self._sock.sendto(state.encode(), self._addr)
            except OSError:
                pass

    def ping(self, wall: float) -> None:
        """Call every loop turn: WATCHDOG=1 when due."""
        if self.watchdog_period is not None and wall >= self._next:
            self.notify("WATCHDOG=1")
            self._next = wall + self.watchdog_period
