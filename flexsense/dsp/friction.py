"""The sign of the motor velocity, as the friction models need it, from the encoder alone."""

from __future__ import annotations

import numpy as np

from .differentiators import central_derivatives, proper_derivative, zero_phase_lowpass

__all__ = ["friction_sign"]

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
    if causal:
        return np.sign(proper_derivative(1, bandwidth, CAUSAL_ORDER, dt).run(position))
    smooth = zero_phase_lowpass(position, bandwidth, dt, order=OFFLINE_ORDER)
    return np.sign(central_derivatives(smooth, dt)[0])
