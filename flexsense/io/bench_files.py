"""Named arrays in the files benches write: MATLAB (v4/v5 by :mod:`scipy.io`, v7.3 as
HDF5), HDF5 (``h5py``, the ``hdf5`` extra) and NI TDMS (``npTDMS``, the ``tdms`` extra).

Each file is read whole into columns, which :mod:`.tables` then checks as it checks CSV:

- a MATLAB variable that is a vector is the column of its name (``t``, ``qm``); a matrix is
  one column per column, ``y_real[:,0]``, ``y_real[:,1]``, … (0-based, as in Python; a
  matrix with more columns than rows is read by rows, ``y_real[0,:]``, …: time runs along
  the longer axis); scalars, strings, cells and structs are no columns;
- a v7.3 file (MATLAB's HDF5) holds its matrices transposed (column-major); they are read
  back in MATLAB's orientation, so a variable has the same columns in v5 and v7.3;
- in an HDF5 file every numeric dataset is named by its path (``run/time``), a matrix as
  above;
- in a TDMS file every channel is ``group/channel``; the time is a channel the user names
  (``--columns time=Log/Time``).

The readers of the extras are imported when such a file is read, so a CSV user needs
neither.
"""

from __future__ import annotations

import importlib
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError

__all__ = ["BENCH_FORMATS", "bench_format", "read_arrays"]

#: File suffix → format.
BENCH_FORMATS = {".mat": "mat", ".h5": "hdf5", ".hdf5": "hdf5", ".tdms": "tdms"}
#: The extra that installs each format's reader.
_EXTRA = {"h5py": "hdf5", "nptdms": "tdms"}


def bench_format(path: str | os.PathLike[str]) -> str | None:
    """The bench format of ``path`` by its suffix (``"mat"``, ``"hdf5"``, ``"tdms"``), or
    None for a table (CSV, Parquet).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    str or None
    """
    return BENCH_FORMATS.get(Path(path).suffix.lower())


def _module(name: str, source: str) -> Any:
    """An optional reader, or a one-line error naming the extra that installs it."""
    try:
        return importlib.import_module(name)
    except ImportError:
        raise DataError(f"{source}: reading this format needs {name}: pip install "
                        f"'flexsense[{_EXTRA[name]}]'") from None


def _columns(name: str, value: Any, out: dict[str, np.ndarray]) -> None:
    """The columns of one array (module notes), added to ``out``."""
    a = np.asarray(value)
    if a.dtype.kind not in "biuf" or a.size < 2:
        return
    if a.ndim > 1 and sum(s > 1 for s in a.shape) <= 1:
        a = a.reshape(-1)
    if a.ndim == 1:
        out[name] = a.astype(float)
    elif a.ndim == 2:
        if a.shape[0] >= a.shape[1]:
            out.update({f"{name}[:,{j}]": a[:, j].astype(float) for j in range(a.shape[1])})
        else:
            out.update({f"{name}[{j},:]": a[j, :].astype(float) for j in range(a.shape[0])})


def _mat(path: Path, source: str) -> dict[str, np.ndarray]:
    io = importlib.import_module("scipy.io")
    try:
        data = io.loadmat(str(path))
    except NotImplementedError:   # v7.3: MATLAB's HDF5
        return _hdf5(path, source, transposed=True)
    except (ValueError, TypeError, OSError) as exc:
        raise DataError(f"{source}: not a readable MATLAB file ({exc})") from None
    out: dict[str, np.ndarray] = {}
    for name, value in data.items():
        if not name.startswith("__"):
            _columns(name, value, out)
    return out


def _hdf5(path: Path, source: str, *, transposed: bool = False) -> dict[str, np.ndarray]:
    h5py = _module("h5py", source)
    out: dict[str, np.ndarray] = {}
    try:
        with h5py.File(path, "r") as f:
            def visit(name: str, obj: Any) -> None:
                if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "biuf":
                    value = obj[()]
                    _columns(name, value.T if transposed else value, out)
            f.visititems(visit)
    except OSError as exc:
        raise DataError(f"{source}: not a readable HDF5 file ({exc})") from None
    return out


def _tdms(path: Path, source: str) -> dict[str, np.ndarray]:
    """A TDMS file's channels; npTDMS's own log lines are held below errors while it reads
    (a damaged file is one refusal line, not its warnings before it)."""
    nptdms = _module("nptdms", source)
    manager = importlib.import_module("nptdms.log").log_manager
    level = manager.log_level
    manager.set_level(logging.ERROR)
    try:
        f = nptdms.TdmsFile.read(path)
    except (ValueError, OSError, KeyError) as exc:
        raise DataError(f"{source}: not a readable TDMS file ({exc})") from None
    finally:
        manager.set_level(level)
    out: dict[str, np.ndarray] = {}
    for group in f.groups():
        for channel in group.channels():
            _columns(f"{group.name}/{channel.name}", channel[:], out)
    return out


def read_arrays(path: Path, source: str) -> dict[str, np.ndarray]:
    """Every column of a bench file (module notes), float64, by its name.

    Parameters
    ----------
    path : Path
    source : str
        The file, for messages.

    Returns
    -------
    dict of str to ndarray

    Raises
    ------
    DataError
        A file its reader refuses, a reader that is not installed, or a file with no
        numeric vector in it.
    """
    fmt = bench_format(path)
    out = _mat(path, source) if fmt == "mat" else _hdf5(path, source) if fmt == "hdf5" \
        else _tdms(path, source)
    if not out:
        raise DataError(f"{source}: no numeric vector or matrix in the file, expected the "
                        f"log's columns")
    return out
