"""Command-line entry point: parsing, dispatch, and the mapping of errors to exit codes.

Exit codes (DESIGN.md): 0 ok, 1 internal error, 2 usage, 3 bad data/config, 4
identification/solver failure, 5 batch finished with some jobs failed. A user error is
one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from typing import Sequence

from ..version import __version__
from ..errors import DataError, DesignError, ConfigError, FlexsenseError, IdentificationError
from . import batch as batch_cmd
from . import demo as demo_cmd
from . import estimate as estimate_cmd
from . import excite as excite_cmd
from . import identify as identify_cmd
from . import simulate as simulate_cmd
from . import validate as validate_cmd

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_DATA, EXIT_IDENT, EXIT_BATCH = 0, 1, 2, 3, 4, 5

COMMANDS = (demo_cmd, simulate_cmd, excite_cmd, identify_cmd, estimate_cmd, batch_cmd,
            validate_cmd)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit 2) instead of the usage block."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="flexsense",
        description="Sensorless identification and external-torque estimation for flexible "
        "multi-mass drives, from motor current and encoder only.",
    )
    parser.add_argument("--version", action="version", version=f"flexsense {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for cmd in COMMANDS:
        cmd.add_parser(sub)
    return parser


def exit_code(exc: FlexsenseError) -> int:
    if isinstance(exc, IdentificationError):
        return EXIT_IDENT
    if isinstance(exc, (DataError, ConfigError, DesignError)):
        return EXIT_DATA
    return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args))
    except FlexsenseError as exc:
        print(f"flexsense {args.command}: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except KeyboardInterrupt:
        print(f"flexsense {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    except Exception as exc:  # a bug: say so, with the traceback for the report
        traceback.print_exc()
        print(f"flexsense {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(this is a bug in flexsense; please report it)", file=sys.stderr)
        return EXIT_INTERNAL


def console_main() -> None:  # pragma: no cover - thin wrapper for the console script
    sys.exit(main())
