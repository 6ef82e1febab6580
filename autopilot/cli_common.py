"""Shared command-line plumbing: one-line errors with exit code 2 for user mistakes, the
parameter options every process takes, the CAN bus options, and stop signals (SIGINT, SIGTERM)
as a clean stop: a flag a loop polls (``on_stop_signals``), or an exception that unwinds a
start-up or a batch (``raise_on_stop_signals``, ``Stopped``)."""

from __future__ import annotations

import argparse
import functools
import os
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn, ParamSpec

import can

from autopilot.links.can_bus import CanBusError, open_bus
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


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stopped(BaseException):
    """SIGINT or SIGTERM, raised in the main thread (where Python runs signal handlers) once
    ``raise_on_stop_signals`` is in force. A BaseException, as KeyboardInterrupt is, so that
    ``except Exception`` clauses let it through to the command's one-line report; a command
    that catches it ends (the stop stays on record: should some library swallow it, the next
    ``raise_on_stop_signals`` raises it again and ``on_stop_signals`` hands it on)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        self.name = signal.Signals(signum).name
        super().__init__(self.name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


class _StopState:
    """What the handler of raise/hold mode does; one per process, as signal handlers are."""

    def __init__(self) -> None:
        self.holding = False  # hold: remember the signal for later instead of raising it
        self.pending: int | None = None  # a held signal, not acted on yet
        # the signal last raised as Stopped; kept, as code that swallows BaseException can
        # lose the exception (an extension module being imported does), so that the next
        # raise_on_stop_signals or on_stop_signals acts on it again
        self.raised: int | None = None
        # what a stop during start-up closes (a CAN bus), until on_stop_signals, when the
        # process's own clean-up takes over
        self.opened: list[Callable[[], None]] = []


_STOP = _StopState()


def _stopping() -> bool:
    """Whether a Stopped is being handled (an except or finally clause on its way out)."""
    return isinstance(sys.exc_info()[1], Stopped)


def _raise_or_hold(signum: int, frame: object) -> None:
    if _stopping():  # the clean-up of a stop runs to its end
        return
    if _STOP.holding:
        if _STOP.pending is None:
            _STOP.pending = signum
        return
    _STOP.raised = signum
    raise Stopped(signum)


def raise_on_stop_signals() -> None:
    """From now on SIGINT and SIGTERM raise Stopped in the main thread (not while a Stopped is
    being handled: its clean-up runs to its end). A signal held meanwhile
    (``hold_stop_signals``), or a Stopped raised before that did not arrive, is raised now."""
    _STOP.holding = False
    for s in STOP_SIGNALS:
        signal.signal(s, _raise_or_hold)
    signum = _STOP.pending if _STOP.pending is not None else _STOP.raised
    _STOP.pending = None
    if signum is not None and not _stopping():
        _STOP.raised = signum
        raise Stopped(signum)


def hold_stop_signals() -> None:
    """From now on SIGINT and SIGTERM are remembered, not raised: the next
    ``raise_on_stop_signals`` raises it, the next ``on_stop_signals`` calls its handler."""
    _STOP.holding = True
    for s in STOP_SIGNALS:
        signal.signal(s, _raise_or_hold)


@contextmanager
def stop_signals_held() -> Iterator[None]:
    """A block that must finish once begun (rows appended to a CSV, a bus opened): in raise
    mode, a stop signal inside it is raised as Stopped when the block ends; in any other mode
    nothing changes."""
    if _STOP.holding or signal.getsignal(signal.SIGTERM) is not _raise_or_hold:
        yield
        return
    hold_stop_signals()
    try:
        yield
    finally:
        raise_on_stop_signals()


def on_stop_signals(handler: Callable[[], None]) -> None:
    """Call handler on SIGINT and SIGTERM (clean shutdown instead of a traceback); at once if a
    signal was held (``hold_stop_signals``) or raised (and lost) before."""
    def _h(signum: int, frame: object) -> None:
        handler()

    for s in STOP_SIGNALS:
        signal.signal(s, _h)
    _STOP.holding = False
    _STOP.opened.clear()
    if _STOP.pending is not None or _STOP.raised is not None:
        _STOP.pending = _STOP.raised = None
        handler()


P = ParamSpec("P")


def stop_during_start_up(prog: str) -> Callable[[Callable[P, int]], Callable[P, int]]:
    """Decorator of a long-running process's ``main``: from its first line until it installs
    the handlers of its loop (``on_stop_signals``), SIGINT or SIGTERM ends it at once with one
    line, ``PROG: stopped by SIGTERM during start-up``, and the exit code 128 + signal (143,
    130), instead of a KeyboardInterrupt traceback or a kill half-way through opening things;
    the CAN bus ``open_can`` opened is shut down. From a ``hold_stop_signals`` on, a stop waits
    for the loop instead (what the process must undo then is undone by its own clean-up)."""
    def wrap(main: Callable[P, int]) -> Callable[P, int]:
        @functools.wraps(main)
        def run(*args: P.args, **kwargs: P.kwargs) -> int:
            raise_on_stop_signals()
            try:
                return main(*args, **kwargs)
            except Stopped as stop:
                for close in reversed(_STOP.opened):
                    close()
                print(f"{prog}: stopped by {stop.name} during start-up", flush=True)
                return stop.exit_code
            except SystemExit:  # a one-line error (fail) during start-up: close what is open
                for close in reversed(_STOP.opened):
                    close()
                raise

        return run

    return wrap


def stdout_may_close(main: Callable[P, int]) -> Callable[P, int]:
    """Decorator of a tool's ``main`` whose output may be piped into a reader that stops
    early (``uuv-sim | head``): the closed pipe ends the tool quietly with the exit code of
    SIGPIPE, 141, as a Unix tool ends, instead of a BrokenPipeError traceback. (Not for the
    daemons: their sockets must report a closed peer, never end the process.)"""
    @functools.wraps(main)
    def run(*args: P.args, **kwargs: P.kwargs) -> int:
        try:
            code = main(*args, **kwargs)
            sys.stdout.flush()
            return code
        except BrokenPipeError:
            # what is still buffered for the closed pipe would fail again at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 128 + signal.SIGPIPE

    return run


def open_can(prog: str, args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """The bus of --can-interface/--can-channel/--can-fd and a --can-log listener, or a
    one-line error (exit 2 for a bad log path, 1 when the bus cannot be opened)."""

    listeners: list[can.Listener] = []
    if getattr(args, "can_log", None):
        try:
            listeners.append(can.Logger(args.can_log))
        except (OSError, ValueError) as exc:
            fail(prog, f"cannot write CAN log {args.can_log}: {exc}")
    with stop_signals_held():  # a bus half-opened by a stop could not be shut down
        try:
            bus = open_bus(args.can_interface, args.can_channel, args.can_fd)
        except CanBusError as exc:
            fail(prog, str(exc), code=1)
        _STOP.opened += [listener.stop for listener in listeners] + [bus.shutdown]
    return bus, listeners
