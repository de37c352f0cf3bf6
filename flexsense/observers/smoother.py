"""The steady-state RTS smoother, and the Kalman filter and smoother over logs in chunks.

The smoother (:func:`rts_smoother`) runs the steady-state filter of :mod:`.kalman`
forward, then ``x[k|N] = x[k|k] + J (x[k+1|N] − x[k+1|k])`` backward, both in the modal
form of their transition matrices. Over a log longer than memory
(:func:`smoother_chunks`), the forward pass goes through the log chunk by chunk and keeps
only the filter's state at the start of each chunk; the backward pass then takes the
chunks last first, runs the filter over each again from its saved state (the cheapest
way to have x[k|k−1] back: the log is read twice, and no per-sample state is stored) and
carries the smoother's own state from chunk to chunk. Each chunk's states go to ``write``
as soon as they are known, last chunk first. :func:`filter_chunks` is the causal filter
over chunks, its state carried along. Both equal the whole-log runs to rounding (tests:
1e-12, chunk sizes that do not divide the log).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..dsp import DEFAULT_CHUNK, chunk_ranges
from ..dsp.chunked import MIN_CHUNK
from ..dsp.modal import ModalRecursion
from ..plant.parameters import Plant
from .kalman import (
    KalmanDesign,
    KalmanEstimate,
    SteadyStateKalman,
    estimate_of,
)
from .kalman_rows import checked_signals, input_rows

__all__ = ["rts_smoother", "smoother_chunks", "filter_chunks"]

#: ``rows(a, b)``: current (held) [A], position [rad] ((m,) or (m, n_y) with chain
#: encoders) and friction sign over rows [a, b), then — for a design with ``loads`` — the
#: known load torques (m, n_l).
Rows = Callable[[int, int], tuple[np.ndarray, ...]]
#: ``write(a, states)``: the estimates x of rows [a, a + m), shape (m, n_x).
Write = Callable[[int, np.ndarray], None]


def rts_smoother(plant: Plant, design: KalmanDesign, current: np.ndarray, position: np.ndarray,
                 friction_sign: np.ndarray, *, loads: np.ndarray | None = None,
                 x0: np.ndarray | None = None) -> KalmanEstimate:
    """Steady-state Rauch–Tung–Striebel smoother over a whole log (zero lag).

    ``x[k|N] = x[k|k] + J (x[k+1|N] − x[k+1|k])``, run backwards in modal form.

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    current, friction_sign : ndarray, shape (N,)
        i_m [A], sign(θ̇_m) (zero-phase: :func:`flexsense.dsp.friction_sign` with
        ``causal=False``).
    position : ndarray, shape (N,) or (N, n_y)
        θ_m [rad] (and the chain encoders of the design, in its order).
    loads : ndarray, shape (N, n_l), optional
        The known load torques of the design's ``loads`` [N·m].
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest; :func:`.start.start_state`).

    Returns
    -------
    KalmanEstimate
        x[k|N]; ``tau_ext_std`` from the steady-state smoothed covariance.

    Raises
    ------
    DataError
        Arrays of different shapes.

    Examples
    --------
    >>> from flexsense import kalman_design, preset, rts_smoother
    >>> from flexsense.plant import interaction_run
    >>> from flexsense.dsp import friction_sign
    >>> plant = preset("table1")
    >>> run = interaction_run(plant, 2.0, n_samples=4000)
    >>> sign = friction_sign(run.position, 1e-3, 100.0, causal=False)
    >>> est = rts_smoother(plant, kalman_design(plant, 1e-3), run.current, run.position, sign)
    >>> est.theta.shape
    (4000, 3)
    """
    current, position, friction_sign = checked_signals(current, position, friction_sign, design.c.shape[0])
    n = current.size
    states = np.empty((n, design.a.shape[0]))

    def put(a: int, x: np.ndarray) -> None:
        states[a:a + x.shape[0]] = x

    def rows(a: int, b: int) -> tuple[np.ndarray, ...]:
        part = (current[a:b], position[a:b], friction_sign[a:b])
        return part if loads is None else part + (loads[a:b],)

    smoother_chunks(plant, design, n, rows, put, chunk=max(n, MIN_CHUNK), x0=x0)
    return estimate_of(plant, design, states, design.p_smooth)


def smoother_chunks(plant: Plant, design: KalmanDesign, n: int, rows: Rows, write: Write, *,
                    chunk: int = DEFAULT_CHUNK, x0: np.ndarray | None = None) -> None:
    """The smoother of :func:`rts_smoother` over N rows read in chunks (module notes).

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    n : int
        Rows N of the log.
    rows : callable
        ``rows(a, b)``: current (held) [A], position [rad], friction sign, each (b − a,).
    write : callable
        ``write(a, x)`` receives x[k|N] of rows [a, a + m), shape (m, n_x), last chunk
        first.
    chunk : int, optional
        Rows per chunk (memory: a few times chunk × n_x floats).
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest).
    """
    d = design
    filt = SteadyStateKalman(plant, d)
    filt.reset(x0)
    pred = filt.prediction
    n_y = d.c.shape[0]  # encoders

    def inputs(a: int, b: int) -> np.ndarray:
        # time on axis 1 throughout: rows (y, i_m, friction torque, loads, [sign]), states ×
        # samples
        current, position, sign, *known = rows(a, b)
        return input_rows(plant, n_y, current, position, sign, known[0] if known else None)

    ranges = chunk_ranges(n, chunk)
    saved = []
    for a, b in ranges:
        saved.append(pred.snapshot())
        u = inputs(a, b)
        xp = pred.run_rows(u)                                       # x[k|k−1]
    # x[k|N] = x[k|k] + e[k] with e[N−1] = 0, e[k] = J e[k+1] + J K ν[k+1] (as
    # x[k+1|k+1] − x[k+1|k] = K ν[k+1]): J multiplies innovations and the smoother's small
    # corrections only, never a whole state — a long chain's J, accurate to 1e-9, times
    # positions of many rad spoiled the estimate (22 masses: NRMSE 0.014 against 0.0005)
    # in reversed time r[m] = e[b−1−m]: the states after each input of a recursion
    # started at e[b] (0 at the log's end), its inputs ν[b], ν[b−1], …, ν[a+1]
    back = ModalRecursion(d.smoother_gain, d.smoother_gain @ d.gain)
    ahead = np.zeros(n_y)  # ν at the first row of the chunk after
    for index in range(len(ranges) - 1, -1, -1):
        a, b = ranges[index]
        if index < len(ranges) - 1:  # the last chunk's x[k|k−1] is still at hand
            pred.restore(saved[index])
            u = inputs(a, b)
            xp = pred.run_rows(u)
        nu = u[:n_y] - d.c @ xp                                    # ν[k] = y[k] − C x[k|k−1]
        xs = xp + d.gain @ nu                                      # x[k|k]
        if b == n:
            if b - a > 1:
                xs[:, :-1] += back.run_rows(nu[:, :0:-1], after=True)[:, ::-1]
        else:
            drive = np.hstack([nu[:, 1:], ahead[:, None]])
            xs += back.run_rows(drive[:, ::-1], after=True)[:, ::-1]
        ahead = nu[:, 0]
        write(a, xs.T)


def filter_chunks(plant: Plant, design: KalmanDesign, n: int, rows: Rows, write: Write, *,
                  chunk: int = DEFAULT_CHUNK, x0: np.ndarray | None = None) -> None:
    """:meth:`.SteadyStateKalman.run` over N rows read in chunks, its state carried along.

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    n : int
        Rows N of the log.
    rows : callable
        ``rows(a, b)``: current (held) [A], position [rad], friction sign, each (b − a,).
    write : callable
        ``write(a, x)`` receives x[k|k] of rows [a, a + m), shape (m, n_x), in order.
    chunk : int, optional
        Rows per chunk.
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest).
    """
    kf = SteadyStateKalman(plant, design)
    kf.reset(x0)
    for a, b in chunk_ranges(n, chunk):
        current, position, sign, *known = rows(a, b)
        write(a, kf.run(current, position, sign, known[0] if known else None).states)
