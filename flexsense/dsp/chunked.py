"""Signals longer than memory: row stores in memory or on a temporary file, and the
zero-phase low-pass run over them in chunks.

A log of 50 M rows does not fit the arrays of a whole-log pipeline (each float64 column
is 400 MB, and a pipeline holds dozens). The long-log paths of flexsense keep their
intermediate signals in a :class:`RowStore` instead — an (N, k) float64 table held in memory
up to :data:`SPILL_ROWS` rows and on an anonymous temporary file beyond — and visit it in
chunks of :data:`DEFAULT_CHUNK` rows, so that peak memory depends on the chunk, not on N.

:func:`zero_phase_lowpass_chunks` is :func:`.zero_phase_lowpass` (``sosfiltfilt`` with an
odd extension) computed in chunks: the forward pass runs chunk by chunk carrying the
sections' state and stores its output; the backward pass runs over the stored chunks in
reverse. Every sample sees the same arithmetic as in one call, so the two agree to
rounding (a test holds them to 1e-12 for chunk sizes that do not divide the log).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from types import TracebackType
from typing import IO

import numpy as np
import scipy.signal

from ..errors import DataError
from .differentiators import lowpass_design

__all__ = ["DEFAULT_CHUNK", "SPILL_ROWS", "RowStore", "chunk_ranges", "zero_phase_lowpass_chunks",
           "mth_of", "every_row"]

#: Rows per chunk of the long-log paths (512 kB per float64 column). Measured on a 10 M-row
#: smoother run (Table I chain): 2^16 rows 10.9 s and 487 MB peak, 2^18 13.3 s and 536 MB,
#: 2^20 19.9 s and 924 MB (smaller chunks stay in cache).
DEFAULT_CHUNK = 1 << 16
#: Rows above which a store is kept on a temporary file instead of in memory (a log of up
#: to about this many rows is read whole by :func:`flexsense.io.open_log`).
SPILL_ROWS = 1 << 20
#: Smallest chunk: the derivatives and the current alignment look one row beyond it.
MIN_CHUNK = 16

Reader = Callable[[int, int], np.ndarray]
Writer = Callable[[int, np.ndarray], None]


def chunk_ranges(n: int, size: int, *, start: int = 0) -> list[tuple[int, int]]:
    """Consecutive ``(a, b)`` row ranges of ``size`` rows covering ``[start, n)``; a tail
    shorter than :data:`MIN_CHUNK` joins the last range (so no range but a lone one is
    shorter than :data:`MIN_CHUNK`).

    Parameters
    ----------
    n : int
        End of the rows (exclusive).
    size : int
        Rows per chunk, at least :data:`MIN_CHUNK`.
    start : int, optional
        First row (default 0).

    Returns
    -------
    list of (int, int)

    Raises
    ------
    DataError
        A chunk size below :data:`MIN_CHUNK`.

    Examples
    --------
    >>> from flexsense.dsp import chunk_ranges
    >>> chunk_ranges(76, 20), chunk_ranges(65, 20)
    ([(0, 20), (20, 40), (40, 60), (60, 76)], [(0, 20), (20, 40), (40, 65)])
    """
    if isinstance(size, bool) or not isinstance(size, int) or size < MIN_CHUNK:
        raise DataError(f"chunk: expected an integer >= {MIN_CHUNK} rows, found {size!r}")
    ranges = [(a, min(a + size, n)) for a in range(start, n, size)]
    if len(ranges) > 1 and ranges[-1][1] - ranges[-1][0] < MIN_CHUNK:
        ranges[-2:] = [(ranges[-2][0], n)]
    return ranges


def mth_of(first: int, step: int) -> slice:
    """The rows of a chunk that starts at row ``first`` whose index in the whole log is a
    multiple of ``step`` (every m-th sample of a long log, chunk by chunk).

    Parameters
    ----------
    first, step : int

    Returns
    -------
    slice
    """
    return slice((-first) % step, None, step)


def every_row(read: Reader, n: int, step: int, *, chunk: int = DEFAULT_CHUNK) -> np.ndarray:
    """Every ``step``-th of N rows read in chunks (a plot of a long log), as one array.

    Parameters
    ----------
    read : callable
        ``read(a, b)``: rows ``[a, b)``, shape (b − a, k).
    n : int
    step : int
    chunk : int, optional

    Returns
    -------
    ndarray, shape (⌈N / step⌉, k)
    """
    # copies: a view would keep each whole chunk alive
    return np.concatenate([read(a, b)[mth_of(a, step)].copy() for a, b in chunk_ranges(n, chunk)])


def _spill_error(exc: OSError, n_bytes: int) -> DataError:
    """A failed write of the store's temporary file, naming its folder (the system's own
    message names none) and the room it needs."""
    what = exc.strerror or str(exc)
    return DataError(f"the temporary folder {tempfile.gettempdir()}: {what} (a store of "
                     f"{n_bytes / 1e6:.3g} MB is kept there for a long log; set TMPDIR to a "
                     f"folder with room)")


class RowStore:
    """An (N, k) float64 table read and written by row ranges, in memory or on disk.

    On disk it is an anonymous temporary file (removed by the system when closed, or when
    the process ends however it ends), in ``TMPDIR``.

    Parameters
    ----------
    n_rows, n_cols : int
    on_disk : bool
        Keep the rows on a temporary file (True) or in an array (False).

    Raises
    ------
    DataError
        A temporary file that cannot be made or written (a full folder), named.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp import RowStore
    >>> with RowStore(5, 2, on_disk=True) as store:
    ...     store.write(1, np.ones((2, 2)))
    ...     float(store.read(0, 3).sum())
    4.0
    """

    def __init__(self, n_rows: int, n_cols: int, *, on_disk: bool) -> None:
        self.n_rows, self.n_cols = int(n_rows), int(n_cols)
        self._file: IO[bytes] | None = None
        self._array: np.ndarray | None = None
        if on_disk:
            try:
                self._file = tempfile.TemporaryFile()
                self._file.truncate(self.n_rows * self.n_cols * 8)
            except OSError as exc:
                raise _spill_error(exc, self.n_rows * self.n_cols * 8) from None
        else:
            self._array = np.zeros((self.n_rows, self.n_cols))

    @classmethod
    def for_rows(cls, n_rows: int, n_cols: int) -> RowStore:
        """A store on disk for more than :data:`SPILL_ROWS` rows, in memory otherwise.

        Parameters
        ----------
        n_rows, n_cols : int

        Returns
        -------
        RowStore
        """
        return cls(n_rows, n_cols, on_disk=n_rows > SPILL_ROWS)

    @property
    def on_disk(self) -> bool:
        return self._file is not None

    def read(self, a: int, b: int) -> np.ndarray:
        """Rows ``[a, b)`` as an array of shape (b − a, k) (read-only: a view of the rows
        in memory, or of the bytes read from disk).

        Parameters
        ----------
        a, b : int

        Returns
        -------
        ndarray

        Raises
        ------
        DataError
            The temporary file ends early (it was truncated under the store), or the store
            was closed.
        """
        if self._array is not None:
            rows = self._array[a:b]
            rows.flags.writeable = False
            return rows
        file = self._disk()
        size = max(b - a, 0) * self.n_cols * 8
        file.seek(a * self.n_cols * 8)
        data = file.read(size)
        if len(data) != size:
            raise DataError(f"temporary file: expected {size} bytes at row {a}, found "
                            f"{len(data)}")
        return np.frombuffer(data).reshape(-1, self.n_cols)

    def write(self, a: int, rows: np.ndarray) -> None:
        """Store ``rows`` (shape (m, k), or (m,) for k = 1) at rows ``[a, a + m)``.

        Parameters
        ----------
        a : int
        rows : ndarray

        Raises
        ------
        DataError
            A closed store.
        """
        values = np.asarray(rows, dtype=float).reshape(-1, self.n_cols)
        if self._array is not None:
            self._array[a:a + values.shape[0]] = values
            return
        file = self._disk()
        try:
            file.seek(a * self.n_cols * 8)
            file.write(np.ascontiguousarray(values).tobytes())
        except OSError as exc:
            raise _spill_error(exc, max(self.n_rows, a + values.shape[0]) * self.n_cols * 8
                               ) from None

    def append(self, rows: np.ndarray) -> None:
        """Add ``rows`` (shape (m, k)) after the last row (a store on disk: a log whose
        length is not known until it has been read).

        Parameters
        ----------
        rows : ndarray

        Raises
        ------
        DataError
            A store in memory (its size is fixed) or a closed one.
        """
        if self._array is not None:
            raise DataError("row store: rows are appended to a store on disk only")
        values = np.asarray(rows, dtype=float).reshape(-1, self.n_cols)
        self.write(self.n_rows, values)
        self.n_rows += values.shape[0]

    def _disk(self) -> IO[bytes]:
        """The temporary file (the store is on disk and open)."""
        if self._file is None or self._file.closed:
            raise DataError("row store: used after it was closed")
        return self._file

    def close(self) -> None:
        """Release the rows (the temporary file is removed)."""
        if self._file is not None:
            self._file.close()
        self._array = None

    def __enter__(self) -> RowStore:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def zero_phase_lowpass_chunks(read: Reader, n: int, write: Writer, cutoff: float, dt: float, *,
                              order: int, chunk: int = DEFAULT_CHUNK) -> None:
    """:func:`.zero_phase_lowpass` over N rows visited in chunks (see the module notes).

    Parameters
    ----------
    read : callable
        ``read(a, b)`` returns rows ``[a, b)`` of the input, shape (b − a, k).
    n : int
        Number of rows N (>= 8).
    write : callable
        ``write(a, y)`` receives the filtered rows starting at row a, last chunk first.
    cutoff : float
        Corner frequency [rad/s].
    dt : float
        Sample interval [s].
    order : int
        Butterworth order.
    chunk : int, optional
        Rows per chunk.

    Raises
    ------
    ObserverDesignError, DataError
        As :func:`.zero_phase_lowpass`; a chunk size below the smallest.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp import zero_phase_lowpass, zero_phase_lowpass_chunks
    >>> x = np.random.default_rng(0).normal(size=(1000, 2))
    >>> y = np.empty_like(x)
    >>> def put(a, rows):
    ...     y[a:a + len(rows)] = rows
    >>> zero_phase_lowpass_chunks(lambda a, b: x[a:b], 1000, put, 300.0, 1e-3, order=4,
    ...                           chunk=170)
    >>> bool(np.max(np.abs(y - zero_phase_lowpass(x, 300.0, 1e-3, order=4))) < 1e-12)
    True
    """
    sos, pad = lowpass_design(cutoff, dt, order=order, n_samples=n)
    ranges = chunk_ranges(n, chunk)
    head = read(0, pad + 1)
    tail = read(n - pad - 1, n)
    zi = scipy.signal.sosfilt_zi(sos)[:, :, np.newaxis]
    left = 2.0 * head[:1] - head[pad:0:-1]    # the odd extension of sosfiltfilt
    right = 2.0 * tail[-1:] - tail[-2::-1]
    with RowStore.for_rows(n, head.shape[1]) as forward:
        _, z = scipy.signal.sosfilt(sos, left, axis=0, zi=zi * left[:1])
        for a, b in ranges:
            y, z = scipy.signal.sosfilt(sos, read(a, b), axis=0, zi=z)
            forward.write(a, y)
        y_right, z = scipy.signal.sosfilt(sos, right, axis=0, zi=z)
        _, z = scipy.signal.sosfilt(sos, y_right[::-1], axis=0, zi=zi * y_right[-1:])
        for a, b in reversed(ranges):
            y, z = scipy.signal.sosfilt(sos, forward.read(a, b)[::-1], axis=0, zi=z)
            write(a, y[::-1])
