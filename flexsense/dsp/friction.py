"""The motor velocity and its sign, as the friction models need them, from the encoder alone."""

from __future__ import annotations

import numpy as np

from .chunked import (
    DEFAULT_CHUNK,
    MIN_CHUNK,
    Reader,
    RowStore,
    Writer,
    chunk_ranges,
    zero_phase_lowpass_chunks,
)
from .differentiators import central_derivatives, proper_derivative

__all__ = ["friction_sign", "friction_sign_chunks", "friction_velocity_chunks"]

#: Order of the zero-phase low-pass before the offline sign (a Butterworth run both ways).
OFFLINE_ORDER = 4
#: Order of the causal proper differentiator's low-pass.
CAUSAL_ORDER = 2


def friction_sign(position: np.ndarray, dt: float, bandwidth: float, *, causal: bool) -> np.ndarray:
    """sign(θ̇_m) from encoder samples, the input of the Coulomb friction term.

    Parameters
    ----------
    position : ndarray, shape (N,)
        Motor position [rad] (or [m]).
    dt : float
        Sample interval [s].
    bandwidth : float
        Differentiation bandwidth [rad/s].
    causal : bool
        True: a causal proper derivative ``s (ω_f/(s+ω_f))²`` (real time). False: a
        zero-phase Butterworth low-pass of order 4 and central differences (offline).

    Returns
    -------
    ndarray, shape (N,)
        −1, 0 or +1 per sample.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.dsp import friction_sign
    >>> t = np.arange(1000) * 1e-3
    >>> s = friction_sign(np.sin(t), 1e-3, 50.0, causal=False)
    >>> int(s[500])
    1
    """
    x = np.asarray(position, dtype=float)
    out = np.empty(x.shape[0])

    def put(a: int, signs: np.ndarray) -> None:
        out[a:a + signs.shape[0]] = signs

    friction_sign_chunks(lambda a, b: x[a:b, np.newaxis], x.shape[0], put, dt, bandwidth,
                         causal=causal, chunk=max(x.shape[0], MIN_CHUNK))
    return out


def friction_sign_chunks(read: Reader, n: int, write: Writer, dt: float, bandwidth: float, *,
                         causal: bool, chunk: int = DEFAULT_CHUNK) -> None:
    """:func:`friction_sign` over N positions read in chunks (a log longer than memory).

    Parameters
    ----------
    read : callable
        ``read(a, b)``: positions of rows [a, b), shape (b − a, 1).
    n : int
        Rows N.
    write : callable
        ``write(a, signs)`` receives −1, 0 or +1 for rows [a, a + m), shape (m,), in order.
    dt : float
        Sample interval [s].
    bandwidth : float
        Differentiation bandwidth [rad/s].
    causal : bool
        As :func:`friction_sign`.
    chunk : int, optional
        Rows per chunk.
    """
    friction_velocity_chunks(read, n, lambda a, v: write(a, np.sign(v)), dt, bandwidth,
                             causal=causal, chunk=chunk)


def friction_velocity_chunks(read: Reader, n: int, write: Writer, dt: float, bandwidth: float,
                             *, causal: bool, chunk: int = DEFAULT_CHUNK) -> None:
    """The velocity whose sign :func:`friction_sign` is, over N positions read in chunks:
    the input of the direction-dependent viscous friction ``ΔB_m |θ̇_m|`` as well.

    Parameters
    ----------
    read : callable
        ``read(a, b)``: positions of rows [a, b), shape (b − a, 1).
    n : int
        Rows N.
    write : callable
        ``write(a, velocity)`` receives θ̇ [rad/s] of rows [a, a + m), shape (m,), in order.
    dt : float
        Sample interval [s].
    bandwidth : float
        Differentiation bandwidth [rad/s].
    causal : bool
        As :func:`friction_sign`.
    chunk : int, optional
        Rows per chunk.
    """
    ranges = chunk_ranges(n, chunk)
    if causal:
        derivative = proper_derivative(1, bandwidth, CAUSAL_ORDER, dt)
        for a, b in ranges:
            write(a, derivative.run(read(a, b)[:, 0]))
        return
    with RowStore.for_rows(n, 1) as smooth:
        zero_phase_lowpass_chunks(read, n, smooth.write, bandwidth, dt, order=OFFLINE_ORDER,
                                  chunk=chunk)
        for a, b in ranges:
            lo, hi = max(a - 1, 0), min(b + 1, n)  # one row of context for the differences
            velocity = central_derivatives(smooth.read(lo, hi)[:, 0], dt)[0]
            write(a, velocity[a - lo:b - lo])
