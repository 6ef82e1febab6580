"""Why did the autopilot start: a marker file in its state directory says how the last run
ended. Written at start ("running", with the pid and time), removed at a clean stop, rewritten
as "reboot" before a MAVLink reboot; still "running" at the next start means the previous run
died without a clean stop (a crash, kill -9, a power loss, the watchdog)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from autopilot.links.atomic_file import write_atomic


class RunMarker:
    def __init__(self, path: Path) -> None:
        self.path = path

    def start(self) -> str:
        """Record this run; return why it started (a sentence for the log and STATUSTEXT)."""
        try:
            previous = self.path.read_text(encoding="utf-8").split()
        except (OSError, UnicodeDecodeError):
            previous = []
        now = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        try:
            write_atomic(self.path, f"running {os.getpid()} {now}\n")
        except OSError:
            pass  # a read-only state directory must not stop the autopilot
        if not previous:
            return "started"
        if previous[0] == "reboot":
            return "restarted: reboot requested over MAVLink"
        pid = previous[1] if len(previous) > 1 else "?"
        since = previous[2] if len(previous) > 2 else "?"
        return (f"restarted after an unclean stop: the previous run (pid {pid}, started "
                f"{since}) ended by a crash, kill -9, power loss or watchdog")

    def stop(self, reboot: bool = False) -> None:
        try:
            if reboot:
                write_atomic(self.path, f"reboot {os.getpid()}\n")
            else:
                self.path.unlink(missing_ok=True)
        except OSError:
            pass
