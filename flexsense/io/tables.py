"""Named columns of numbers in files, through pyarrow: CSV (plain or gzip) and Parquet.

The format follows the file name: ``.parquet``; ``.csv.gz`` (or any ``.gz``) for gzip
CSV; anything else is plain CSV. Every reader and writer of logs and tables in flexsense
comes here, so the command line, batch jobs and :func:`flexsense.read_log` read a file the
same way.

CSV is parsed by pyarrow's multithreaded reader, as float64, only the columns asked for.
Quotes are not special (a quoted number is a contract error, as before) and empty lines
are skipped. When pyarrow refuses the data, or the values break the contract (an empty
cell, NaN, inf), a second, line-by-line pass over the text finds the exact row and column
to report, so no message names less than the file, the row and the column.

CSV is written with the shortest decimal form that reads back to the same float64 (bit
for bit), header unquoted; a ``.gz`` name is gzip-compressed; Parquet keeps float64
columns as they are. Output is atomic (:mod:`.atomic`).
"""

from __future__ import annotations

import gzip
import io
import math
import os
import zlib
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Literal

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from ..errors import DataError
from .atomic import atomic_write_file

__all__ = ["file_format", "read_columns", "format_table", "write_table"]

FileFormat = Literal["csv", "csv.gz", "parquet"]

#: Errors a damaged gzip stream raises while it is read.
_GZIP_ERRORS = (EOFError, gzip.BadGzipFile, zlib.error)


def file_format(path: str | os.PathLike[str]) -> FileFormat:
    """The format of a log or table file, from its name.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    {"csv", "csv.gz", "parquet"}
    """
    name = Path(path).name.lower()
    if name.endswith(".parquet"):
        return "parquet"
    if name.endswith(".gz"):
        return "csv.gz"
    return "csv"


@contextmanager
def _text(path: Path, source: str) -> Iterator[IO[str]]:
    """The file's text (gzip decompressed), UTF-8 with an optional byte-order mark."""
    f: IO[str] = (gzip.open(path, "rt", encoding="utf-8-sig", newline=None)
                  if file_format(path) == "csv.gz"
                  else open(path, encoding="utf-8-sig", newline=None))  # closed below
    try:
        yield f
    except UnicodeDecodeError as exc:
        raise DataError(f"{source}: byte {exc.start}: expected UTF-8 text, found binary "
                        "data") from None
    except _GZIP_ERRORS as exc:
        raise DataError(f"{source}: not a complete gzip file ({exc}); the file is damaged "
                        "or truncated") from None
    finally:
        f.close()


def _header(line: str, source: str) -> list[str]:
    names = [c.strip().strip('"').strip("'").strip() for c in line.rstrip("\r\n").split(",")]
    if len(names) == 1 and ";" in names[0]:
        raise DataError(f"{source}: row 1: expected ',' as separator, found ';'")
    if len(names) == 1 and "\t" in names[0]:
        raise DataError(f"{source}: row 1: expected ',' as separator, found a tab")
    for i, nm in enumerate(names):
        if not nm:
            raise DataError(f"{source}: row 1, column {i + 1}: expected a column name, found ''")
    seen: set[str] = set()
    for nm in names:
        if nm in seen:
            raise DataError(f"{source}: row 1: duplicate column {nm!r}")
        seen.add(nm)
    return names


def _diagnose(path: Path, names: list[str], source: str) -> DataError:
    """The first row that breaks the contract (the slow path, taken on failures only)."""
    width = len(names)
    with _text(path, source) as f:
        f.readline()
        lines = enumerate(f, start=2)
        for lineno, line in lines:
            if not line.strip():
                continue
            cells = line.rstrip("\n").split(",")
            if len(cells) != width:
                if not line.endswith("\n") and next(lines, None) is None:
                    return DataError(
                        f"{source}: row {lineno} (the last): expected {width} fields, found "
                        f"{len(cells)}; the file ends mid-row (truncated?)")
                return DataError(f"{source}: row {lineno}: expected {width} fields, found "
                                 f"{len(cells)}")
            for name, cell in zip(names, cells):
                try:
                    v = float(cell)
                except ValueError:
                    return DataError(f"{source}: row {lineno}, column {name!r}: expected a "
                                     f"number, found {cell.strip()!r}")
                if not math.isfinite(v):
                    return DataError(f"{source}: row {lineno}, column {name!r}: expected a "
                                     f"finite number, found {cell.strip()!r}")
    return DataError(f"{source}: could not be parsed as numbers")


def _check_file(path: Path, source: str) -> None:
    if not path.exists():
        raise DataError(f"{source}: no such file")
    if path.is_dir():
        raise DataError(f"{source}: expected a log file, found a directory")


def _missing(source: str, required: Mapping[str, str], names: list[str], hint: str) -> None:
    for canon, name in required.items():
        if name not in names:
            raise DataError(f"{source}: row 1: missing required column {name!r} ({canon}); "
                            f"found columns: {', '.join(names)}{hint}")


def _floats(col: pa.ChunkedArray) -> np.ndarray:
    """An Arrow column as a contiguous float64 array (nulls as NaN)."""
    return np.ascontiguousarray(col.to_numpy(zero_copy_only=False), dtype=float)


def _read_csv(path: Path, source: str, required: Mapping[str, str],
              wanted: Callable[[str], bool], hint: str) -> tuple[list[str], dict[str, np.ndarray]]:
    with _text(path, source) as f:
        first = f.readline()
    if not first.strip():
        raise DataError(f"{source}: empty file, expected a header row")
    names = _header(first, source)
    _missing(source, required, names, hint)
    use = [nm for nm in names if wanted(nm)]
    try:
        table = pa_csv.read_csv(
            path,
            read_options=pa_csv.ReadOptions(column_names=names, skip_rows=1),
            parse_options=pa_csv.ParseOptions(quote_char=False, newlines_in_values=False),
            convert_options=pa_csv.ConvertOptions(
                include_columns=use, column_types={nm: pa.float64() for nm in use},
                null_values=[""], strings_can_be_null=False, quoted_strings_can_be_null=False))
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise _diagnose(path, names, source) from None
    except (pa.ArrowException, *_GZIP_ERRORS, OSError) as exc:
        if file_format(path) == "csv.gz":
            raise DataError(f"{source}: not a complete gzip file ({exc}); the file is damaged "
                            "or truncated") from None
        raise DataError(f"{source}: cannot be read ({exc})") from None
    if table.num_rows == 0:
        raise DataError(f"{source}: header only, expected data rows after row 1")
    data = {}
    for nm in use:
        col = table.column(nm)
        values = _floats(col)
        if col.null_count or not np.all(np.isfinite(values)):
            raise _diagnose(path, names, source)
        data[nm] = values
    return names, data


def _read_parquet(path: Path, source: str, required: Mapping[str, str],
                  wanted: Callable[[str], bool], hint: str
                  ) -> tuple[list[str], dict[str, np.ndarray]]:
    try:
        parquet = pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:
        raise DataError(f"{source}: not a readable Parquet file ({exc})") from None
    schema = parquet.schema_arrow
    names = list(schema.names)
    if len(set(names)) != len(names):
        dup = next(nm for nm in names if names.count(nm) > 1)
        raise DataError(f"{source}: duplicate column {dup!r}")
    _missing(source, required, names, hint)
    use = [nm for nm in names if wanted(nm)]
    for nm in use:
        kind = schema.field(nm).type
        if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
            raise DataError(f"{source}: column {nm!r}: expected numbers, found {kind}")
    try:
        table = parquet.read(columns=use)
    except (pa.ArrowException, OSError) as exc:
        raise DataError(f"{source}: cannot be read ({exc})") from None
    if table.num_rows == 0:
        raise DataError(f"{source}: no rows, expected data")
    data = {}
    for nm in use:
        col = table.column(nm)
        values = _floats(col)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:  # nulls become NaN
            r = int(bad[0])
            found = "an empty cell" if not col.is_valid()[r].as_py() else repr(float(values[r]))
            raise DataError(f"{source}: row {r + 1}, column {nm!r}: expected a finite number, "
                            f"found {found}")
        data[nm] = values
    return names, data


def read_columns(path: str | os.PathLike[str], required: Mapping[str, str],
                 wanted: Callable[[str], bool], *, missing_hint: str = ""
                 ) -> tuple[list[str], dict[str, np.ndarray]]:
    """Header names and the parsed, validated columns of a log or table file.

    Parameters
    ----------
    path : path-like
        CSV, gzip CSV or Parquet (see :func:`file_format`).
    required : mapping of str to str
        Canonical name → the file's name of each column that must exist.
    wanted : callable
        Which columns to parse (by the file's name); the others are not read.
    missing_hint : str, optional
        Appended to the missing-column refusal (what fixes it, such as ``--join``).

    Returns
    -------
    names : list of str
        Every column of the file, in file order.
    columns : dict of str to ndarray
        The wanted columns, float64, shape (N,), finite.

    Raises
    ------
    DataError
        One line naming the file, the row or column, what was expected and found.
    """
    path = Path(path)
    source = str(path)
    _check_file(path, source)
    if file_format(path) == "parquet":
        return _read_parquet(path, source, required, wanted, missing_hint)
    return _read_csv(path, source, required, wanted, missing_hint)


def _table(columns: Mapping[str, np.ndarray]) -> pa.Table:
    return pa.table({nm: np.asarray(v, dtype=float) for nm, v in columns.items()})


def _header_line(columns: Mapping[str, np.ndarray]) -> bytes:
    return (",".join(columns) + "\n").encode()


_NO_HEADER = pa_csv.WriteOptions(include_header=False)
#: gzip level of ``.csv.gz`` output: 1 writes 4-5x faster than 6 for 6 % more bytes.
GZIP_LEVEL = 1


def format_table(columns: Mapping[str, np.ndarray]) -> str:
    """Named columns of equal length as CSV text: a header row, then the shortest decimal
    form of each float64 that reads back to the same value bit for bit.

    Parameters
    ----------
    columns : mapping of str to ndarray
        Column name → values, each shape (N,).

    Returns
    -------
    str
    """
    buf = io.BytesIO()
    buf.write(_header_line(columns))
    pa_csv.write_csv(_table(columns), buf, write_options=_NO_HEADER)
    return buf.getvalue().decode()


def write_table(path: str | os.PathLike[str], columns: Mapping[str, np.ndarray]) -> None:
    """Write named columns of equal length as CSV, gzip CSV or Parquet (by the file name,
    :func:`file_format`), atomically, streaming from pyarrow to the file.

    Parameters
    ----------
    path : path-like
        The file to write (replaced atomically).
    columns : mapping of str to ndarray
        Column name → values, each shape (N,).

    Raises
    ------
    DataError
        The folder does not exist or cannot be written.
    """
    fmt = file_format(path)
    table = _table(columns)
    header = _header_line(columns)

    def write(tmp: str) -> None:
        if fmt == "parquet":
            pq.write_table(table, tmp)
        elif fmt == "csv.gz":
            with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0,
                                                       compresslevel=GZIP_LEVEL) as out:
                out.write(header)
                pa_csv.write_csv(table, out, write_options=_NO_HEADER)
        else:
            with pa.OSFile(tmp, "wb") as sink:
                sink.write(header)
                pa_csv.write_csv(table, sink, write_options=_NO_HEADER)

    atomic_write_file(path, write)
