"""Shared command-line plumbing: one-line errors with exit code 2 for user mistakes, the
parameter options every process takes, and the CAN bus options."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from typing import Any, NoReturn

from autopilot.links.parm_file import load_parm_files
from autopilot.vehicle.param_registry import ParamError, ParamSet

EXIT_USAGE = 2


class ArgumentParser(argparse.ArgumentParser):
    """argparse with a single-line error (no usage dump) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def fail(prog: str, message: str, code: int = EXIT_USAGE) -> NoReturn:
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(code)


def add_param_options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--params", nargs="+", default=[], metavar="FILE",
                    help=".parm files applied in order over the defaults")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="set one parameter (after --params); repeatable")


def params_from_args(args: argparse.Namespace) -> ParamSet:
    """Defaults, then --params files, then --set (raises ParamError / ParamFileError)."""
    params = load_parm_files(args.params)
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            raise ParamError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise ParamError(f"--set {name.strip()}: {value!r} is not a number") from None
        params.set(name.strip(), number)
    return params


def add_can_options(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--can-interface", metavar="NAME",
                    help="python-can interface (default: python-can configuration, else "
                    "udp_multicast)")
    ap.add_argument("--can-channel", metavar="CHANNEL",
                    help="python-can channel (udp_multicast default: ff01::7575:7634)")
    ap.add_argument("--can-fd", action="store_true",
                    help="CAN FD framing (63 data bytes per frame); every node must agree")


def on_stop_signals(handler: Callable[[], None]) -> None:
    """Call handler on SIGINT and SIGTERM (clean shutdown instead of a traceback)."""
    def _h(signum: int, frame: object) -> None:
        handler()

    signal.signal(signal.SIGINT, _h)
    signal.signal(signal.SIGTERM, _h)


def open_can(prog: str, args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """The bus of --can-interface/--can-channel/--can-fd and a --can-log listener, or a
    one-line error (exit 2 for a bad log path, 1 when the bus cannot be opened)."""
    import can

    from autopilot.links.can_bus import CanBusError, open_bus

    listeners: list[can.Listener] = []
    if getattr(args, "can_log", None):
        try:
            listeners.append(can.Logger(args.can_log))
        except (OSError, ValueError) as exc:
            fail(prog, f"cannot write CAN log {args.can_log}: {exc}")
    try:
        bus = open_bus(args.can_interface, args.can_channel, args.can_fd)
    except CanBusError as exc:
        fail(prog, str(exc), code=1)
    return bus, listeners
