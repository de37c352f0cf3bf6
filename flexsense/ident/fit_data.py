"""The output-error fit's samples (:mod:`.model`) on a row store, read in chunks.

Per kept sample of the anchor's motor signals (:func:`.regressors.motor_signal_chunks`),
the store holds the time, the chain's inputs — the anchor's acceleration, its velocity when
the plant has friction to the frame, and each known torque (a logged ``load_torque_j``
through the low-pass, less the Coulomb friction to the frame in the anchor's direction) —
the outputs the model is matched to (the reflected torque, each measured twist
``θ_j − θ_a/R_j`` and each transducer, all through the same zero-phase low-pass) and the
anchor's speed, which decides the samples left out (:data:`STANDSTILL_FRACTION`). A store
of more than :data:`flexsense.dsp.SPILL_ROWS` rows is a temporary file
(:class:`flexsense.dsp.RowStore`) and every pass of the fit reads it a chunk at a time, so
the fit's memory does not grow with the log's length. The inputs between samples
(:func:`.anchored.cubic_rows`) are interpolated chunk by chunk, each chunk with its
neighbouring samples: the values are those of the whole signal's interpolation exactly.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from types import TracebackType

import numpy as np

from ..dsp import RowStore, chunk_ranges, zero_phase_lowpass_chunks
from ..io import LogSource
from ..plant.parameters import Plant
from ..records import Record
from .anchored import cubic_rows
from .chain import reflected_torque
from .modal_runner import CHUNK
from .regressors import MotorSignals

__all__ = ["FitColumns", "FitData", "fit_data", "STANDSTILL_FRACTION"]

#: Samples slower than this fraction of the top speed count as stuck (with Coulomb
#: friction their friction torque is unknown) and are left out of the residual.
STANDSTILL_FRACTION = 0.02


@dataclass(frozen=True)
class FitColumns(Record):
    """What the fit reads from a log, by column.

    Attributes
    ----------
    anchor : str
        The anchor's encoder: ``position`` (the motor's) or ``position_j``.
    reflected : bool
        Whether the reflected torque is an output (the motor is the anchor).
    twists : tuple of (str, float)
        Each fitted chain encoder and the gear reach ``R_j`` its twist divides the
        anchor's position by.
    shafts : tuple of str
        The fitted ``shaft_torque_j`` columns.
    torques : tuple of (str or None, float)
        Each known torque's ``load_torque_j`` column (None: none logged) and the Coulomb
        friction to the frame of its mass [N·m].
    ground : bool
        Whether the anchor's velocity is an input (friction to the frame).
    coulomb : bool
        Whether samples at a standstill are left out (the plant has Coulomb friction).
    """

    anchor: str
    reflected: bool
    twists: tuple[tuple[str, float], ...] = ()
    shafts: tuple[str, ...] = ()
    torques: tuple[tuple[str | None, float], ...] = ()
    ground: bool = False
    coulomb: bool = False

    @property
    def n_inputs(self) -> int:
        return 1 + int(self.ground) + len(self.torques)

    @property
    def n_outputs(self) -> int:
        return int(self.reflected) + len(self.twists) + len(self.shafts)


class FitData:
    """The fit's samples on a row store (module notes); made by :func:`fit_data`.

    Parameters
    ----------
    store : RowStore
        Rows of time, inputs, outputs and speed.
    n_rows : int
        Rows written (the motor signals' kept samples).
    columns : FitColumns
    substeps : int
        Runge–Kutta steps per sample of the inputs' interpolation.
    """

    def __init__(self, store: RowStore, n_rows: int, columns: FitColumns, substeps: int) -> None:
        self._store, self._rows, self._substeps = store, n_rows, substeps
        self._inputs = slice(1, 1 + columns.n_inputs)
        self._outputs = slice(self._inputs.stop, self._inputs.stop + columns.n_outputs)
        self.n_outputs = columns.n_outputs
        # the samples fitted: the last row is the inputs' interpolation's alone
        self.n_samples = n_rows - 1
        top = max((float(np.max(np.abs(self._store.read(a, b)[:, -1])))
                   for a, b in self._ranges()), default=0.0)
        self.stuck = STANDSTILL_FRACTION * top if columns.coulomb else -np.inf

    def head(self, samples: int) -> FitData:
        """The first ``samples`` samples, a view on the same store with the same
        standstill threshold (close the whole, never a view).

        Parameters
        ----------
        samples : int

        Returns
        -------
        FitData
        """
        view = copy.copy(self)
        view._rows = min(samples + 1, self._rows)  # and the inputs' interpolation's row
        view.n_samples = view._rows - 1
        return view

    def _ranges(self) -> list[tuple[int, int]]:
        return chunk_ranges(self.n_samples, CHUNK)

    def inputs(self) -> Iterator[np.ndarray]:
        """The chain's inputs between samples, chunk by chunk.

        Yields
        ------
        ndarray, shape (n_u (2 substeps + 1), m)
            As :func:`.anchored.interpolated` of each input, stacked.
        """
        last = self._rows - 1
        for a, b in self._ranges():
            lo, hi = max(a - 1, 0), min(b + 2, self._rows)
            x = self._store.read(lo, hi)[:, self._inputs]
            parts = [x]
            if a == 0:  # the ends extended linearly, as the whole signal's
                parts.insert(0, 2 * x[:1] - x[1:2])
            if hi - 1 == last:
                parts.append(2 * x[-1:] - x[-2:-1])
            rows = cubic_rows(np.concatenate(parts), self._substeps)
            yield rows.transpose(2, 0, 1).reshape(-1, b - a)

    def outputs(self, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """The measured outputs of samples ``[a, b)`` and which of them are kept.

        Parameters
        ----------
        a, b : int

        Returns
        -------
        target : ndarray, shape (n_out, b − a)
        keep : ndarray of bool, shape (b − a,)
        """
        rows = self._store.read(a, b)
        return rows[:, self._outputs].T, rows[:, -1] > self.stuck

    def times(self, a: int, b: int) -> np.ndarray:
        """The times of samples ``[a, b)`` [s].

        Parameters
        ----------
        a, b : int

        Returns
        -------
        ndarray, shape (b − a,)
        """
        return np.array(self._store.read(a, b)[:, 0])

    def kept_statistics(self) -> tuple[int, np.ndarray, np.ndarray]:
        """The kept samples' count and each output's mean and standard deviation over
        them (two passes).

        Returns
        -------
        count : int
        mean, std : ndarray, shape (n_out,)
        """
        count, total = 0, np.zeros(self.n_outputs)
        for a, b in self._ranges():
            target, keep = self.outputs(a, b)
            count += int(keep.sum())
            total += target[:, keep].sum(axis=1)
        mean = total / max(count, 1)
        square = np.zeros(self.n_outputs)
        for a, b in self._ranges():
            target, keep = self.outputs(a, b)
            square += np.sum((target[:, keep] - mean[:, None]) ** 2, axis=1)
        return count, mean, np.sqrt(square / max(count, 1))

    def close(self) -> None:
        """Release the rows (a temporary file is removed)."""
        self._store.close()

    def __enter__(self) -> FitData:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def fit_data(plant: Plant, run: LogSource, signals: Iterable[MotorSignals], columns: FitColumns,
             bandwidth: float, substeps: int) -> FitData:
    """The fit's samples of ``run`` on a row store (module notes).

    Parameters
    ----------
    plant : Plant
        Its actuator gives the reflected torque (:func:`.chain.reflected_torque`).
    run : Log or SpooledLog
    signals : iterable of MotorSignals
        The anchor's motor signals of ``run``, in consecutive chunks (one: the whole log's).
    columns : FitColumns
    bandwidth : float
        The motor signals' zero-phase low-pass [rad/s], which the sensors pass through too.
    substeps : int
        Runge–Kutta steps per sample.

    Returns
    -------
    FitData
        To be closed (a context manager).
    """
    n = run.n_samples
    measured = [c for c, _ in columns.twists] + list(columns.shafts)
    sensed = measured + [c for c, _ in columns.torques if c is not None]

    def sensor_rows(a: int, b: int) -> np.ndarray:
        part = run[a:b]
        anchor = (part.motor_position("the output-error fit") if columns.anchor == "position"
                  else part.sensors[columns.anchor])
        cols = [part.sensors[c] - anchor / reach for c, reach in columns.twists]
        return np.column_stack(cols + [part.sensors[c] for c in sensed[len(cols):]])

    store = RowStore.for_rows(n, 2 + columns.n_inputs + columns.n_outputs)
    try:
        with RowStore.for_rows(n, max(len(sensed), 1)) as filtered:
            if sensed:
                zero_phase_lowpass_chunks(sensor_rows, n, filtered.write, bandwidth, run.dt,
                                          order=4)
            first: int | None = None
            rows = 0
            for sig in signals:
                first = sig.first if first is None else first
                f = filtered.read(sig.first, sig.first + sig.n_samples)
                inputs = [sig.acceleration] + ([sig.velocity] if columns.ground else [])
                inputs += [(0.0 if c is None else f[:, sensed.index(c)])
                           - coulomb * sig.friction_sign for c, coulomb in columns.torques]
                outputs = [reflected_torque(plant, sig)] if columns.reflected else []
                outputs += [f[:, j] for j in range(len(measured))]
                store.write(sig.first - first, np.column_stack(
                    [sig.time, *inputs, *outputs, np.abs(sig.velocity)]))
                rows = sig.first - first + sig.n_samples
        return FitData(store, rows, columns, substeps)
    except BaseException:
        store.close()
        raise
