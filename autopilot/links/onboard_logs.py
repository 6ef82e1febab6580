"""The vehicle's onboard logs: a directory with each run's recordings, served over MAVLink.

``uuv-autopilot --onboard-logs DIR`` records every run as ``run-NNNN.tlog`` (all MAVLink
traffic) and ``run-NNNN.csv`` (the controller log, the ``uuv-sim`` schema) in DIR, and keeps
the last ``KEEP_RUNS`` runs. Ground stations list and download them with the MAVLink log
protocol (``log_transfer.py``): one log entry per file, numbered 1 ... N oldest first, a run's
tlog before its CSV. The current run's files are listed too, at their size when asked.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

KEEP_RUNS = 20
_NAME = re.compile(r"run-(\d{4,})\.(tlog|csv)$")
_KIND_ORDER = {"tlog": 0, "csv": 1}


class OnboardLogError(OSError):
    pass


@dataclass(frozen=True)
class LogEntry:
    id: int  # 1-based, as MAVLink's LOG_ENTRY
    path: Path
    size: int
    time_utc: int  # s, the file's last write


class OnboardLogs:
    def __init__(self, directory: Path) -> None:
        self.dir = directory
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OnboardLogError(f"cannot make the onboard log directory {directory}: "
                                  f"{exc.strerror}") from None
        self.current: tuple[Path, Path] | None = None

    def _runs(self) -> dict[int, list[Path]]:
        runs: dict[int, list[Path]] = {}
        for p in self.dir.iterdir():
            m = _NAME.match(p.name)
            if m and p.is_file():
                runs.setdefault(int(m.group(1)), []).append(p)
        return runs

    def start_run(self) -> tuple[Path, Path]:
        """This run's tlog and CSV paths (a new run number); older runs beyond KEEP_RUNS go."""
        runs = self._runs()
        number = max(runs, default=0) + 1
        for old in sorted(runs)[:max(0, len(runs) + 1 - KEEP_RUNS)]:
            for p in runs[old]:
                p.unlink(missing_ok=True)
        self.current = (self.dir / f"run-{number:04d}.tlog", self.dir / f"run-{number:04d}.csv")
        return self.current

    def entries(self) -> list[LogEntry]:
        files = [p for _, ps in sorted(self._runs().items()) for p in
                 sorted(ps, key=lambda q: _KIND_ORDER[q.suffix[1:]])]
        out: list[LogEntry] = []
        for p in files:
            try:
                st = p.stat()
            except OSError:
                continue  # erased meanwhile
            out.append(LogEntry(len(out) + 1, p, st.st_size, int(st.st_mtime)))
        return out

    def erase(self) -> int:
        """Delete every log but the current run's (being written); how many files went."""
        keep = set(self.current or ())
        n = 0
        for ps in self._runs().values():
            for p in ps:
                if p not in keep:
                    p.unlink(missing_ok=True)
                    n += 1
        return n
