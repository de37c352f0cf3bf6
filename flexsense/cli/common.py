"""Argument helpers shared by the sub-commands (no numerics here)."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from types import ModuleType
from typing import Any

from ..errors import ConfigError, FlexsenseError, UsageError
from ..io.atomic import remove_stale_parts
from ..io.guard import refuse_outputs_on_inputs
from ..io.log import Log, read_log
from ..io.merge import JoinSpec, ResampleSpec
from ..io.sampling import check_drive_rate
from ..io.spooled import LogSource, SpooledLog, open_log
from ..io.window import Window
from ..observers.torque_model import TorqueSpec
from ..records import json_document

SCHEMA_VERSION = 1


def key_value_map(option: str) -> Callable[[str], dict[str, str]]:
    """argparse type for ``a=x,b=y`` options such as ``--columns`` and ``--units``."""

    def parse(text: str) -> dict[str, str]:
        out: dict[str, str] = {}
        for part in re.split(r",(?![^\[]*\])", text):  # not the comma of y[:,1]
            key, sep, value = part.partition("=")
            if not sep or not key.strip() or not value.strip():
                raise argparse.ArgumentTypeError(
                    f"expected NAME=VALUE[,NAME=VALUE...], found {part!r}"
                )
            if key.strip() in out:
                raise argparse.ArgumentTypeError(
                    f"{key.strip()!r} is given twice ({out[key.strip()]!r} and "
                    f"{value.strip()!r}); expected each name once")
            out[key.strip()] = value.strip()
        return out

    parse.__name__ = option
    return parse


def add_log_options(parser: argparse.ArgumentParser) -> None:
    """``--columns``, ``--units``, ``--join`` and ``--resample`` for commands that read
    logs (:func:`read_log_of` reads with them)."""
    parser.add_argument("--columns", type=key_value_map("columns"), default=None,
                        metavar="time=t,current=i_m,...",
                        help="map canonical column names to the log's own names, any kind "
                        "(time, current, torque, position, velocity, position_i, "
                        "shaft_torque_i, load_torque_i, true_*; names with spaces quoted)")
    parser.add_argument("--units", type=key_value_map("units"), default=None,
                        metavar="position=deg,current=mA,...",
                        help="units of the log's columns by canonical name (converted to SI; "
                        "position_i like position, shaft_torque_i, load_torque_i and torque "
                        "in 'N m', 'mN m', 'N mm', 'kN m', N or kN)")
    parser.add_argument("--join", type=argparse_type("join", JoinSpec.parse), default=None,
                        metavar="OTHER[:OFFSET_S]",
                        help="a second file on the same clock (its time + OFFSET_S is the "
                        "log's); its columns are interpolated onto the log's time base and "
                        "the log is cut to the span both cover")
    parser.add_argument("--resample", type=argparse_type("resample", ResampleSpec.parse),
                        default=None, metavar="HZ[:upsample]",
                        help="put a jittering log on a uniform time base at HZ (anti-aliased "
                        "where it decimates; a rate above the slowest file's needs :upsample)")


def read_log_of(args: argparse.Namespace, path: str, *, truth: bool = False,
                join: bool = True) -> Log:
    """The log at ``path`` read with the command's log options (``join=False``: without
    ``--join``, for a second run), sampled as a drive's (:func:`.check_drive_rate`)."""
    log = read_log(path, columns=args.columns, units=args.units, truth=truth,
                   join=args.join if join else None, resample=args.resample)
    check_drive_rate(log.fs, path)
    return log


@contextmanager
def opened_log(args: argparse.Namespace, path: str, *, truth: bool = False,
               join: bool = True) -> Iterator[LogSource]:
    """:func:`read_log_of` for a log of any length (:func:`flexsense.io.open_log`): a long
    log is spooled to a temporary file, removed when the block ends."""
    log = open_log(path, columns=args.columns, units=args.units, truth=truth,
                   join=args.join if join else None, resample=args.resample)
    try:
        check_drive_rate(log.fs, path)
        yield log
    finally:
        if isinstance(log, SpooledLog):
            log.close()


def json_text(kind: str, body: Mapping[str, Any]) -> str:
    """One JSON object with ``schema_version`` and ``kind`` first, as text (ends in a
    newline)."""
    doc: dict[str, Any] = {"schema_version": SCHEMA_VERSION, "kind": kind}
    doc.update(body)
    return json_document(doc)


def emit_json(kind: str, body: Mapping[str, Any]) -> None:
    """Print one JSON object with ``schema_version`` on stdout."""
    sys.stdout.write(json_text(kind, body))


def _bounded_float(name: str, allow_zero: bool) -> Callable[[str], float]:
    bound = ">= 0" if allow_zero else "> 0"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, found {text!r}") from None
        if not ((v >= 0 if allow_zero else v > 0) and v != float("inf")):
            raise argparse.ArgumentTypeError(f"expected a finite number {bound}, found {text!r}")
        return v

    parse.__name__ = name
    return parse


def positive_float(name: str) -> Callable[[str], float]:
    """argparse type: a finite number > 0."""
    return _bounded_float(name, allow_zero=False)


def nonnegative_float(name: str) -> Callable[[str], float]:
    """argparse type: a finite number >= 0."""
    return _bounded_float(name, allow_zero=True)


def say(message: str) -> None:
    """A message for the user, on stderr."""
    print(message, file=sys.stderr)


def argparse_type(name: str, parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """An argparse type from a library parser that raises a FlexsenseError (usage error)."""

    def wrapped(text: str) -> Any:
        try:
            return parse(text)
        except FlexsenseError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[-1]) from None

    wrapped.__name__ = name
    return wrapped


def torque_model_option(text: str) -> TorqueSpec | str:
    """``--torque-model``: a kind, or ``auto`` (through :func:`argparse_type`)."""
    if text == "auto":
        return text
    try:
        return TorqueSpec.parse(text)
    except ConfigError as exc:
        raise ConfigError(str(exc).replace(" or harmonic:", ", harmonic:").replace(
            ", found", " or auto, found")) from None


def current_noise_option(text: str) -> float | str:
    """``--current-noise``: a number >= 0, or ``auto`` (argparse's type)."""
    return text if text == "auto" else nonnegative_float("current-noise")(text)


def intensity_option(text: str) -> float | str:
    """``--torque-intensity``: a positive number, ``auto`` or ``default`` (argparse's type)."""
    return text if text in ("auto", "default") else positive_float("torque-intensity")(text)


def intensity_range_option(text: str) -> tuple[float, float]:
    """``--intensity-range``: ``LO:HI``, two numbers > 0 (argparse's type; LO < HI is the
    options' check)."""
    lo, sep, hi = text.partition(":")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected LO:HI, found {text!r}")
    bound = positive_float("intensity-range")
    return bound(lo), bound(hi)


def delay_option(text: str) -> float | str:
    """``--delay``: seconds within ±1 s, or ``auto`` (argparse's type).

    Parameters
    ----------
    text : str

    Returns
    -------
    float or "auto"

    Raises
    ------
    argparse.ArgumentTypeError
        Neither ``auto`` nor a number, or not within ±1 s.
    """
    if text == "auto":
        return text
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds or 'auto', found {text!r}") from None
    if not (math.isfinite(value) and abs(value) < 1.0):
        raise argparse.ArgumentTypeError(f"expected seconds within +-1 s, found {text!r}")
    return value


def add_window_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--window T0:T1`` (:class:`flexsense.io.Window`): the rows ``what`` uses."""
    parser.add_argument("--window", type=argparse_type("window", Window.parse), default=None,
                        metavar="T0:T1", help=f"{what} the rows whose time (the log's own time "
                        f"column) lies in [T0, T1] seconds")


def add_plot_option(parser: argparse.ArgumentParser, what: str) -> None:
    parser.add_argument("--plot", metavar="PNG", default=None,
                        help=f"write a figure: {what} (needs the 'plot' extra, matplotlib)")


def seed_option(text: str) -> int:
    """``--seed``: an integer in [0, 2^63) (argparse's type).

    Parameters
    ----------
    text : str

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        Not an integer, or out of range.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, found {text!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2^63), found {text!r}")
    return value


@contextmanager
def as_usage() -> Iterator[None]:
    """The options record built from the command line: what it refuses is a usage error
    (exit 2), as argparse's own are (a jobs file's refusals stay exit 3).

    Yields
    ------
    None

    Raises
    ------
    UsageError
        In place of the record's ConfigError, with its message.
    """
    try:
        yield
    except UsageError:
        raise
    except ConfigError as exc:
        raise UsageError(str(exc)) from None


#: The options through which a command reads files (a value that is no existing file, such
#: as a preset name or a signal kind, is skipped by the guard).
INPUT_OPTIONS = ("plant", "log", "logs", "second", "signal", "reference", "jobs", "join")


def command_inputs(args: argparse.Namespace) -> list[str]:
    """Every file the command reads, from its options (:data:`INPUT_OPTIONS`)."""
    found: list[str] = []
    for option in INPUT_OPTIONS:
        value = getattr(args, option, None)
        for item in value if isinstance(value, list) else [value]:
            path = item.path if isinstance(item, JoinSpec) else item
            if isinstance(path, str) and path:
                found.append(path)
    return found


def check_outputs(args: argparse.Namespace) -> None:
    """Every file the command will write (``--out``, ``--plot``) checked before any work
    (:func:`flexsense.io.guard.refuse_outputs_on_inputs`): a regular file or a new path,
    neither one of the command's inputs (:func:`command_inputs`) nor the other output;
    the temporary files that an interrupted write of the same destination left are removed,
    said in a line.

    Parameters
    ----------
    args : argparse.Namespace

    Raises
    ------
    DataError
        A destination that cannot take the file, or one that is an input or the other
        output.
    """
    outputs = {f"--{o}": getattr(args, o, None) for o in ("out", "plot")}
    refuse_outputs_on_inputs(outputs, command_inputs(args))
    for path in (p for p in outputs.values() if p):
        dest = os.path.realpath(path)
        for part in remove_stale_parts(os.path.dirname(dest), [os.path.basename(dest)]):
            say(f"removed {part}: left by an interrupted write of {path}")


def load_plots(path: str | None) -> ModuleType | None:
    """The plotting module when ``--plot`` was given, checked before any work is done
    (so a missing matplotlib fails at once, with nothing written)."""
    if path is None:
        return None
    from .. import plots  # matplotlib is an optional extra: only --plot loads it

    plots.require_matplotlib()
    return plots


class ProgressBar:
    """A tqdm bar on stderr when stderr is a terminal and not ``quiet`` (tqdm is the
    optional ``progress`` extra; without it, or off a terminal, nothing is shown)."""

    def __init__(self, total: int | None, unit: str, quiet: bool,
                 desc: str | None = None) -> None:
        self._bar = None
        if quiet or not sys.stderr.isatty():
            return
        try:
            from tqdm import tqdm  # optional extra: progress bars only
        except ImportError:
            return
        self._bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr,
                         dynamic_ncols=True, leave=False)

    def update(self, text: str = "") -> None:
        if self._bar is not None:
            self._bar.update(1)
            if text:
                self._bar.set_postfix_str(text, refresh=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def describe_preparation(step: str, what: Any) -> str:
    """One line on what ``--join`` or ``--resample`` did (``step`` a key of
    ``Log.preparation``)."""
    if step == "current_timing":
        return f"{what} (an interpolated current is its value at t_k)"
    alias = (f", anti-aliased at {what['anti_alias_hz']:.4g} Hz"
             if what.get("anti_alias_hz") else "")
    if step == "join":
        lo, hi = what["overlap_s"]
        return (f"{what['file']} (offset {what['offset_s']:+g} s, {what['from_fs']:.6g} Hz): "
                f"{', '.join(what['columns'])} interpolated onto {lo:.6g}..{hi:.6g} s{alias}")
    return f"{what['from_fs']:.6g} Hz -> {what['fs']:.6g} Hz{alias}"
