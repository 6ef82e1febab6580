"""MAVProxy/ArduPilot parameter files: ``NAME VALUE`` per line, ``#`` comments.

Mission Planner's ``NAME,VALUE`` is accepted on read. Unknown names, unparsable, non-finite
and out-of-range values are rejected with the file, line and parameter named.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

from autopilot.links.atomic_file import write_atomic
from autopilot.vehicle.param_registry import REGISTRY, ParamError, ParamSet


class ParamFileError(ValueError):
    pass


_SEP = re.compile(r"[\s,]+")


def parse_parm(text: str, source: str) -> list[tuple[int, str, float]]:
    """(line number, name, value) for every assignment, validated against the registry."""
    out: list[tuple[int, str, float]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = _SEP.split(line)
        if len(fields) != 2:
            raise ParamFileError(f"{source}:{lineno}: expected 'NAME VALUE', got {raw.strip()!r}")
        name, text_value = fields
        if name not in REGISTRY:
            raise ParamFileError(f"{source}:{lineno}: unknown parameter {name!r}")
        try:
            value = float(text_value)
        except ValueError:
            raise ParamFileError(
                f"{source}:{lineno}: {name}: {text_value!r} is not a number") from None
        try:
            out.append((lineno, name, REGISTRY[name].check(value)))
        except ParamError as exc:
            raise ParamFileError(f"{source}:{lineno}: {exc}") from None
    return out


def load_parm(path: str | os.PathLike[str], into: ParamSet) -> ParamSet:
    """Apply a .parm file to a copy of ``into`` and return it (``into`` is left unchanged)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamFileError(f"{path}: cannot read parameter file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ParamFileError(f"{path}: not a text parameter file") from None
    out = into.copy()
    for _lineno, name, value in parse_parm(text, str(path)):
        out.set(name, value)
    return out


def load_parm_files(
    paths: Iterable[str | os.PathLike[str]], base: ParamSet | None = None
) -> ParamSet:
    params = base.copy() if base is not None else ParamSet()
    for p in paths:
        params = load_parm(p, params)
    return params


def format_parm(params: ParamSet, names: Iterable[str] | None = None) -> str:
    lines = [f"{n:<16} {params[n]!r}" for n in (names if names is not None else params)]
    return "\n".join(lines) + "\n"


def save_parm(path: str | os.PathLike[str], params: ParamSet, header: str = "",
              names: Iterable[str] | None = None) -> None:
    """Write parameters (all, or ``names``) atomically (temporary file, fsync, rename)."""
    body = "".join(f"# {h}\n" for h in header.splitlines()) + format_parm(params, names)
    write_atomic(path, body)
