"""Command-line entry point: parsing, dispatch, and the mapping of errors to exit codes.

Exit codes (docs/conventions.md, "Exit codes and JSON"): 0 ok, 1 internal error, 2 usage, 3 bad data/config, 4
identification/solver failure, 5 batch finished with some jobs failed. A user error is
one line on stderr, never a traceback: besides the toolkit's own errors, the operating
system's (a file that cannot be read or written, a full or read-only file system: exit 3,
naming the file), memory that runs out and input nested too deep (exit 3) are said in one
line here, at the boundary. Numerical warnings are not printed: every result is checked
for finite values before it is written (:class:`flexsense.errors.NumericalError`, exit 4).
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import threading
import traceback
import warnings
from collections.abc import Sequence
from typing import Any, NoReturn

from ..errors import (
    ConfigError,
    DataError,
    DesignError,
    FlexsenseError,
    IdentificationError,
    NumericalError,
    UsageError,
)
from ..version import __version__

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_DATA, EXIT_IDENT, EXIT_BATCH = 0, 1, 2, 3, 4, 5

#: Every command: its module in this package (imported only when the command runs, so
#: ``--help`` and ``--version`` never load CasADi or cvxpy) and its one-line help.
COMMANDS: dict[str, str] = {
    "demo": "the whole pipeline on the built-in Table I rig",
    "simulate": "simulate the rig and write a log with ground truth",
    "excite": "design an excitation current",
    "identify": "identify the actuator or the chain from a log",
    "estimate": "estimate the external torque from current and encoder",
    "frf": "the measured frequency response with coherence, and the plant's over it",
    "lump": "reduce a long chain to one whose modes a log can hold",
    "init": "a starting plant file: the chain read off the log's frequency response",
    "export": "the causal Kalman filter as dependency-free C99 for the drive",
    "batch": "run identification/estimation jobs over many logs",
    "monitor": "identify over windows or logs and watch each parameter for changes",
    "report": "one self-contained HTML page of results, to read in a browser",
    "validate": "check a log or a plant file and print what was found",
}


def _given_once(base: type[argparse.Action]) -> type[argparse.Action]:
    """``base`` refusing an option given twice (argparse keeps the last, silently)."""

    class Once(base):  # type: ignore[misc, valid-type]
        def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                     values: Any, option_string: str | None = None) -> None:
            given = getattr(parser, "given", None)
            if option_string is not None and isinstance(given, set):
                if self.dest in given:
                    parser.error(f"argument {'/'.join(self.option_strings)}: given twice; "
                                 f"expected it once")
                given.add(self.dest)
            super().__call__(parser, namespace, values, option_string)

    Once.__name__ = f"Once{base.__name__}"
    return Once


#: The actions that keep one value, each refusing a repeat.
_ONCE: dict[type[argparse.Action], type[argparse.Action]] = {base: _given_once(base) for base in (
    argparse._StoreAction, argparse._StoreConstAction, argparse._StoreTrueAction,
    argparse._StoreFalseAction)}


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit 2) instead of the usage block, and an
    option given twice refused (argparse would keep the last)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        self.given: set[str] = set()
        return super().parse_known_args(args, namespace)

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        if type(action) in _ONCE:
            action.__class__ = _ONCE[type(action)]
        return action


def _command_of(argv: Sequence[str]) -> str | None:
    """The command named on the command line (the first word that is not an option)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; only ``command`` (None: none) gets its full arguments, the
    others are listed by name and help."""
    parser = _Parser(
        prog="flexsense",
        description="Sensorless identification and external-torque estimation for flexible "
        "multi-mass drives, from motor current and encoder only.",
    )
    parser.add_argument("--version", action="version", version=f"flexsense {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, help_text in COMMANDS.items():
        p = sub.add_parser(name, help=help_text)
        if name == command:
            importlib.import_module(f".{name}", __package__).configure(p)
    return parser


def exit_code(exc: FlexsenseError) -> int:
    """The exit code of a toolkit error (module notes)."""
    if isinstance(exc, (IdentificationError, NumericalError)):
        return EXIT_IDENT
    if isinstance(exc, UsageError):
        return EXIT_USAGE
    if isinstance(exc, (DataError, ConfigError, DesignError)):
        return EXIT_DATA
    return EXIT_INTERNAL


class Terminated(BaseException):
    """SIGTERM or SIGHUP, raised where the command is (so that its ``finally`` clauses
    run and its temporary files are removed)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminated(signum: int, frame: object) -> None:
    raise Terminated(signum)


#: The signals that end a command as Ctrl-C does (SIGHUP: its terminal closed).
STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    words = sys.argv[1:] if argv is None else list(argv)
    # SIGTERM and SIGHUP end a command as Ctrl-C does, from before the parser imports the
    # command's modules (seconds, for CasADi and cvxpy): its temporary files are removed on
    # the way out (the batch command installs its own handlers, which stop at the next poll)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, _terminated) for s in STOP_SIGNALS} if main_thread else {}
    try:
        try:
            args = build_parser(_command_of(words)).parse_args(words)
        except (KeyboardInterrupt, Terminated) as stop:
            return _stopped(_command_of(words), stop)
        except Exception as exc:  # a signal inside an extension's import comes out wrapped
            wrapped = _stop_within(exc)
            if wrapped is None:
                raise
            return _stopped(_command_of(words), wrapped)
        return _run(args)
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)


def _run(args: argparse.Namespace) -> int:
    """The command, its errors as one line and an exit code."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # results are checked instead
            return int(args.run(args))
    except FlexsenseError as exc:
        print(f"flexsense {args.command}: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except OSError as exc:  # the file system's answer, about the user's file
        if isinstance(exc, BrokenPipeError):
            return EXIT_OK
        where = f"{exc.filename}: " if exc.filename else ""
        what = exc.strerror or (os.strerror(exc.errno) if exc.errno else str(exc))
        print(f"flexsense {args.command}: error: {where}{what}", file=sys.stderr)
        return EXIT_DATA
    except MemoryError:
        print(f"flexsense {args.command}: error: not enough memory for what the inputs ask "
              f"(a shorter log or duration, a lower rate, or fewer masses)", file=sys.stderr)
        return EXIT_DATA
    except RecursionError:
        print(f"flexsense {args.command}: error: an input is nested too deeply to read",
              file=sys.stderr)
        return EXIT_DATA
    except (KeyboardInterrupt, Terminated) as stop:
        return _stopped(args.command, stop)
    except Exception as exc:  # a bug: say so, with the traceback for the report
        wrapped = _stop_within(exc)
        if wrapped is not None:  # a signal that came inside a C extension, which wrapped it
            return _stopped(args.command, wrapped)
        traceback.print_exc()
        print(f"flexsense {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(this is a bug in flexsense; please report it)", file=sys.stderr)
        return EXIT_INTERNAL


def _stop_within(exc: BaseException) -> KeyboardInterrupt | Terminated | None:
    """The Ctrl-C or the stop signal an exception was raised from: a signal that arrives
    while a C extension (CasADi, numpy) calls back into Python comes out as that
    extension's ``SystemError`` with the signal's exception as its cause."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, (KeyboardInterrupt, Terminated)):
            return link
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return None


def _stopped(command: str | None, stop: KeyboardInterrupt | Terminated) -> int:
    """The line and the exit code of a command stopped by Ctrl-C or a signal."""
    who = f"flexsense {command}" if command else "flexsense"
    if isinstance(stop, Terminated):
        print(f"{who}: terminated by {signal.Signals(stop.signum).name}", file=sys.stderr)
        return 128 + stop.signum
    print(f"{who}: interrupted", file=sys.stderr)
    return 130


def console_main() -> None:  # pragma: no cover - thin wrapper for the console script
    code = main()
    if code >= 128:  # stopped by a signal: everything is written or removed already, and
        # the interpreter's teardown can wait for good on a process pool whose worker was
        # killed mid-send (concurrent.futures joins its manager thread at exit)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
