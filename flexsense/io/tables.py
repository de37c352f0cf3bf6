"""Named columns of numbers in files, through pyarrow: CSV (plain or gzip) and Parquet;
MATLAB, HDF5 and TDMS files are read by :mod:`.bench_files` and checked here the same way.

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
import stat
import zlib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Literal

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from ..errors import DataError
from .atomic import atomic_write_file
from .bench_files import bench_format, read_arrays

__all__ = ["file_format", "check_regular_file", "read_columns", "iter_columns", "format_table", "write_table",
           "write_table_chunks"]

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


#: The largest magnitude a log's value may have: beyond it the estimators' squares and
#: sums overflow (a log of ±1e308 gave an all-NaN estimate); no SI quantity of a drive
#: comes near it, so a value this large is a unit or format error.
MAX_MAGNITUDE = 1e100


def _too_large(source: str, row: int, name: str, found: str) -> str:
    return (f"{source}: row {row}, column {name!r}: expected a number of magnitude at most "
            f"{MAX_MAGNITUDE:g}, found {found} (a unit or format error?)")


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
                    if "_" in cell:  # Python's float() takes 1_000; a CSV reader does not
                        raise ValueError(cell)
                    v = float(cell)
                except ValueError:
                    return DataError(f"{source}: row {lineno}, column {name!r}: expected a "
                                     f"number, found {cell.strip()!r}")
                if not math.isfinite(v):
                    return DataError(f"{source}: row {lineno}, column {name!r}: expected a "
                                     f"finite number, found {cell.strip()!r}")
                if abs(v) > MAX_MAGNITUDE:
                    return DataError(_too_large(source, lineno, name, cell.strip()))
    return DataError(f"{source}: could not be parsed as numbers")


def _check_file(path: Path, source: str) -> None:
    check_regular_file(path, source, "a log file")


def check_regular_file(path: Path, source: str, what: str) -> None:
    """Refuse what is not a regular file before it is opened: a folder, and a FIFO or a
    device, whose reads never end (``/dev/zero``) or wait for a writer forever.

    Parameters
    ----------
    path : Path
    source : str
        The name for messages.
    what : str
        What was expected (``"a log file"``).

    Raises
    ------
    DataError
        No such file, or not a regular one.
    """
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise DataError(f"{source}: no such file") from None
    except OSError as exc:
        raise DataError(f"{source}: cannot be read ({exc.strerror})") from None
    if stat.S_ISDIR(mode):
        raise DataError(f"{source}: expected {what}, found a directory")
    if not stat.S_ISREG(mode):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a device" if (
            stat.S_ISCHR(mode) or stat.S_ISBLK(mode)) else "a socket or other special file"
        raise DataError(f"{source}: expected {what}, found {kind} (only regular files are "
                        f"read)")


#: Canonical name → the file's name of a required column, or of its alternatives.
Required = Mapping[str, str | tuple[str, ...]]


def _missing(source: str, required: Required, names: list[str], hint: str) -> None:
    for canon, name in required.items():
        either = (name,) if isinstance(name, str) else name
        if not any(nm in names for nm in either):
            alternatives = "".join(f" or {nm!r}" for nm in either[1:])
            raise DataError(f"{source}: row 1: missing required column {either[0]!r} ({canon})"
                            f"{alternatives}; found columns: {', '.join(names)}{hint}")


def _floats(col: pa.ChunkedArray) -> np.ndarray:
    """An Arrow column as a contiguous float64 array (nulls as NaN)."""
    return np.ascontiguousarray(col.to_numpy(zero_copy_only=False), dtype=float)


def _read_csv(path: Path, source: str, required: Required,
              wanted: Callable[[str], bool], hint: str) -> tuple[list[str], dict[str, np.ndarray]]:
    names, use = _csv_header(path, source, required, wanted, hint)
    with _arrow_errors(path, names, source):
        table = pa_csv.read_csv(path, **_csv_options(names, use))
    if table.num_rows == 0:
        raise DataError(f"{source}: header only, expected data rows after row 1")
    return names, _csv_values(table, use, path, names, source)


#: The longest header row read [characters]: beyond it the file is no CSV log (a sparse
#: file of NUL bytes made the reader take gigabytes as one header line).
MAX_HEADER_CHARS = 1 << 20


def _csv_header(path: Path, source: str, required: Required,
                wanted: Callable[[str], bool], hint: str) -> tuple[list[str], list[str]]:
    """Every column name of a CSV file, and those to parse."""
    with _text(path, source) as f:
        first = f.readline(MAX_HEADER_CHARS + 1)
    if len(first) > MAX_HEADER_CHARS and not first.endswith("\n"):
        raise DataError(f"{source}: row 1: no line end within {MAX_HEADER_CHARS} characters, "
                        f"expected a header row of column names (a binary or truncated file?)")
    if "\x00" in first:
        raise DataError(f"{source}: row 1: NUL bytes, expected a header row of column names "
                        f"(a binary file?)")
    if not first.strip():
        raise DataError(f"{source}: empty file, expected a header row")
    names = _header(first, source)
    _missing(source, required, names, hint)
    return names, [nm for nm in names if wanted(nm)]


def _csv_options(names: list[str], use: list[str], block_size: int | None = None
                 ) -> dict[str, object]:
    return {
        "read_options": pa_csv.ReadOptions(column_names=names, skip_rows=1,
                                           **({} if block_size is None else
                                              {"block_size": block_size})),
        "parse_options": pa_csv.ParseOptions(quote_char=False, newlines_in_values=False),
        "convert_options": pa_csv.ConvertOptions(
            include_columns=use, column_types={nm: pa.float64() for nm in use},
            null_values=[""], strings_can_be_null=False, quoted_strings_can_be_null=False)}


@contextmanager
def _arrow_errors(path: Path, names: list[str], source: str) -> Iterator[None]:
    """Arrow's refusals of a CSV file as the one-line messages of the contract."""
    try:
        yield
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        raise _diagnose(path, names, source) from None
    except (pa.ArrowException, *_GZIP_ERRORS, OSError) as exc:
        if file_format(path) == "csv.gz":
            raise DataError(f"{source}: not a complete gzip file ({exc}); the file is damaged "
                            "or truncated") from None
        raise DataError(f"{source}: cannot be read ({exc})") from None


def _csv_values(table: pa.Table | pa.RecordBatch, use: list[str], path: Path, names: list[str],
                source: str) -> dict[str, np.ndarray]:
    data = {}
    for nm in use:
        col = table.column(nm)
        values = _floats(col)
        if col.null_count or not np.all(np.isfinite(values)) \
                or float(np.abs(values).max(initial=0.0)) > MAX_MAGNITUDE:
            raise _diagnose(path, names, source)
        data[nm] = values
    return data


def _read_parquet(path: Path, source: str, required: Required,
                  wanted: Callable[[str], bool], hint: str
                  ) -> tuple[list[str], dict[str, np.ndarray]]:
    parquet, names, use = _parquet_schema(path, source, required, wanted, hint)
    with _parquet_errors(source):
        table = parquet.read(columns=use)
    if table.num_rows == 0:
        raise DataError(f"{source}: no rows, expected data")
    return names, _parquet_values(table, use, source, 0)


def _parquet_schema(path: Path, source: str, required: Required,
                    wanted: Callable[[str], bool], hint: str
                    ) -> tuple[pq.ParquetFile, list[str], list[str]]:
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
    return parquet, names, use


def _parquet_values(table: pa.Table | pa.RecordBatch, use: list[str], source: str,
                    first: int) -> dict[str, np.ndarray]:
    """The columns of rows ``first, first + 1, …`` of a Parquet file, validated."""
    data = {}
    for nm in use:
        col = table.column(nm)
        values = _floats(col)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:  # nulls become NaN
            r = int(bad[0])
            found = "an empty cell" if not col.is_valid()[r].as_py() else repr(float(values[r]))
            raise DataError(f"{source}: row {first + r + 1}, column {nm!r}: expected a finite "
                            f"number, found {found}")
        big = np.flatnonzero(np.abs(values) > MAX_MAGNITUDE)
        if big.size:
            raise DataError(_too_large(source, first + int(big[0]) + 1, nm,
                                       repr(float(values[big[0]]))))
        data[nm] = values
    return data


def read_columns(path: str | os.PathLike[str], required: Required,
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
    if bench_format(path) is not None:
        return _read_bench(path, source, required, wanted, missing_hint)
    if file_format(path) == "parquet":
        return _read_parquet(path, source, required, wanted, missing_hint)
    return _read_csv(path, source, required, wanted, missing_hint)


def _read_bench(path: Path, source: str, required: Required,
                wanted: Callable[[str], bool], hint: str
                ) -> tuple[list[str], dict[str, np.ndarray]]:
    """A MATLAB, HDF5 or TDMS file's columns (:mod:`.bench_files`), checked as Parquet's."""
    arrays = read_arrays(path, source)
    names = list(arrays)
    _missing(source, required, names, hint)
    use = [nm for nm in names if wanted(nm)]
    lengths = {nm: arrays[nm].size for nm in use}
    if len(set(lengths.values())) > 1:
        short, long = min(lengths, key=lengths.__getitem__), max(lengths, key=lengths.__getitem__)
        raise DataError(f"{source}: column {long!r} has {lengths[long]} samples, {short!r} "
                        f"{lengths[short]}: expected columns of one length")
    return names, _parquet_values(pa.table({nm: arrays[nm] for nm in use}), use, source, 0)


#: Bytes of CSV text per parsed block of :func:`iter_columns`.
CSV_BLOCK = 1 << 24


def iter_columns(path: str | os.PathLike[str], required: Required,
                 wanted: Callable[[str], bool], *, rows: int, missing_hint: str = ""
                 ) -> tuple[list[str], Iterator[dict[str, np.ndarray]]]:
    """:func:`read_columns` in consecutive blocks of rows, for files longer than memory.

    The header is read and checked at once; the blocks (at most ``rows`` rows each of one
    Parquet row group — a row group is read whole —, :data:`CSV_BLOCK` bytes of text for
    CSV) are parsed and validated as they are drawn, with the same one-line errors, rows
    numbered in the whole file.

    Parameters
    ----------
    path : path-like
    required : mapping of str to str
    wanted : callable
    rows : int
        Rows per block (Parquet).
    missing_hint : str, optional

    Returns
    -------
    names : list of str
        Every column of the file, in file order.
    blocks : iterator of dict of str to ndarray
        The wanted columns of each block, float64, finite.

    Raises
    ------
    DataError
        A missing file or column at once; bad values while the blocks are drawn, and a
        file with no data rows at its end.
    """
    path = Path(path)
    source = str(path)
    _check_file(path, source)
    if bench_format(path) is not None:  # read whole: one block
        names, data = _read_bench(path, source, required, wanted, missing_hint)
        return names, iter([data])
    if file_format(path) == "parquet":
        parquet, names, use = _parquet_schema(path, source, required, wanted, missing_hint)

        def parquet_blocks() -> Iterator[dict[str, np.ndarray]]:
            first = 0
            # row group by row group: iter_batches reads ahead through the whole file
            # (its memory grew with the file's length, measured)
            for group in range(parquet.num_row_groups):
                with _parquet_errors(source):
                    table = parquet.read_row_group(group, columns=use)
                for batch in table.to_batches(max_chunksize=rows):
                    yield _parquet_values(batch, use, source, first)
                    first += batch.num_rows
                del table
            if first == 0:
                raise DataError(f"{source}: no rows, expected data")
        return names, parquet_blocks()
    names, use = _csv_header(path, source, required, wanted, missing_hint)

    def csv_blocks() -> Iterator[dict[str, np.ndarray]]:
        found = 0
        with _arrow_errors(path, names, source):
            reader = pa_csv.open_csv(path, **_csv_options(names, use, CSV_BLOCK))
            for batch in reader:
                if batch.num_rows:
                    found += batch.num_rows
                    yield _csv_values(batch, use, path, names, source)
        if found == 0:
            raise DataError(f"{source}: header only, expected data rows after row 1")
    return names, csv_blocks()


@contextmanager
def _parquet_errors(source: str) -> Iterator[None]:
    try:
        yield
    except (pa.ArrowException, OSError) as exc:
        raise DataError(f"{source}: cannot be read ({exc})") from None


def _table(columns: Mapping[str, np.ndarray]) -> pa.Table:
    """Float columns, and text where a column holds strings (a monitor's window names)."""
    return pa.table({nm: pa.array(np.asarray(v).tolist(), pa.string())
                     if np.asarray(v).dtype.kind in "US" else np.asarray(v, dtype=float)
                     for nm, v in columns.items()})


def _header_line(columns: Iterable[str]) -> bytes:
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
        Column name → values, each shape (N,): numbers, or strings (written as text).

    Raises
    ------
    DataError
        The folder does not exist or cannot be written.
    """
    write_table_chunks(path, list(columns), [columns])


def write_table_chunks(path: str | os.PathLike[str], names: Sequence[str],
                       chunks: Iterable[Mapping[str, np.ndarray]]) -> None:
    """:func:`write_table` for a table that arrives in consecutive blocks of rows: each
    block is written as it is drawn from ``chunks`` (memory: one block), and the file
    appears, whole, only once the last one is written.

    Parameters
    ----------
    path : path-like
        The file to write (replaced atomically; nothing is left if a block fails).
    names : sequence of str
        The columns, in file order.
    chunks : iterable of mapping of str to ndarray
        Blocks of rows: column name → values, equal lengths within a block.

    Raises
    ------
    DataError
        The folder does not exist or cannot be written.
    """
    fmt = file_format(path)
    if bench_format(path) is not None:
        raise DataError(f"{path}: flexsense writes tables as .csv, .csv.gz or .parquet, not "
                        f"{Path(path).suffix}")
    order = list(names)
    header = _header_line(order)

    def tables() -> Iterator[pa.Table]:
        for block in chunks:
            yield _table({nm: block[nm] for nm in order})

    def write(tmp: str) -> None:
        if fmt == "parquet":
            blocks = tables()
            first = next(blocks, None) or pa.table({nm: pa.array([], pa.float64())
                                                    for nm in order})
            # no dictionary encoding: float columns rarely repeat, and a dictionary of a
            # million distinct values costs the writer and the reader more than it saves
            with pq.ParquetWriter(tmp, first.schema, use_dictionary=False) as parquet:
                parquet.write_table(first)
                for table in blocks:
                    parquet.write_table(table)
        elif fmt == "csv.gz":
            with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0,
                                                       compresslevel=GZIP_LEVEL) as out:
                out.write(header)
                for table in tables():
                    pa_csv.write_csv(table, out, write_options=_NO_HEADER)
        else:
            with pa.OSFile(tmp, "wb") as sink:
                sink.write(header)
                for table in tables():
                    pa_csv.write_csv(table, sink, write_options=_NO_HEADER)

    atomic_write_file(path, write)
