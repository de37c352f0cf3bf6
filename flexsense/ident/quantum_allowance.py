"""The encoder's quantum as an allowance of the chain's output-error fit.

The fit drives the chain model with the anchor's measured motion, and a coarse encoder's
quantization is noise in that input: an errors-in-variables bias that no residual-based
standard error sees. It is worst on what the motor side sees least — the springs behind a
gear, whose motion reaches the motor divided by the ratio — and it does not grow smoothly
with the quantum: past some coarseness the fit breaks away. So the fit is repeated with
the anchor's encoder read at :data:`COARSER` times its quantum (the same log, rounded to
the coarser grid), started from the optimum; how far each estimate moves is added to its
standard error in quadrature, and an estimate that moves by more than :data:`DECIDES`
times itself is decided by the quantum rather than by the log: refused, naming it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from types import MappingProxyType

import numpy as np

from ..dsp.quantum import read_quantum
from ..errors import IdentificationError
from ..io import Log
from ..records import Finding

__all__ = ["COARSER", "DECIDES", "coarsened", "quantum_allowance"]

#: The coarser quantum's factor.
COARSER = math.sqrt(2.0)
#: A move of the estimate by more than this factor (either way) with the coarser quantum.
DECIDES = 1.5


def coarsened(log: Log, encoder: str) -> tuple[Log, float] | None:
    """``log`` with ``encoder`` (``position`` or ``position_j``) rounded to :data:`COARSER`
    times its quantum, and that quantum; None where the encoder shows none (an exact or a
    noisy position).

    Parameters
    ----------
    log : Log
    encoder : str

    Returns
    -------
    (Log, float) or None
    """
    values = log.position if encoder == "position" else log.sensors[encoder]
    if values is None:
        return None
    quantum = read_quantum(values, log.dt).value
    if quantum <= 0.0:
        return None
    step = COARSER * quantum
    rounded = np.round(values / step) * step
    if encoder == "position":
        return dataclasses.replace(log, position=rounded), quantum
    sensors = dict(log.sensors)
    sensors[encoder] = rounded
    return dataclasses.replace(log, sensors=MappingProxyType(sensors)), quantum


def quantum_allowance(refit: Callable[[], np.ndarray] | None, scales: np.ndarray,
                      labels: Sequence[str], quantum: float) -> tuple[np.ndarray, Finding]:
    """How far each log-scale moves with the coarser quantum (module notes), and the note
    that says so.

    Parameters
    ----------
    refit : callable or None
        The fit's log-scales with the coarser encoder; None where there is no quantum to
        coarsen (zeros, said in a note).
    scales : ndarray
        The fit's log-scales.
    labels : sequence of str
        What each log-scale is, for the refusal.
    quantum : float
        The encoder's quantum, for the note.

    Returns
    -------
    moves : ndarray
        The moves (log-scale), shape of ``scales``.
    note : Finding
        ``quantum``: what the standard errors hold.

    Raises
    ------
    IdentificationError
        An estimate the quantum decides.
    """
    if refit is None:
        return np.zeros_like(scales), Finding(
            "quantum", "standard errors without the quantum's allowance: the encoder shows "
            "no quantum")
    try:
        moved = np.abs(refit() - scales)
    except IdentificationError as exc:
        raise IdentificationError(
            f"the encoder's quantum decides the fit: with it {COARSER:.3g}x coarser the fit "
            f"is refused ({exc}); log a finer encoder or fit fewer parameters") from None
    worst = int(np.argmax(moved))
    if moved[worst] > math.log(DECIDES):
        raise IdentificationError(
            f"the encoder's quantum decides {labels[worst]}: it moves by a factor "
            f"{math.exp(moved[worst]):.3g} with the quantum {COARSER:.3g}x coarser "
            f"({quantum:.3g} -> {COARSER * quantum:.3g}); log a finer encoder, fit the "
            f"uniform profile (no --per-spring), or log a sensor behind the gear")
    return np.asarray(moved), Finding(
        "quantum", f"standard errors hold the quantum's allowance: the change of each "
        f"estimate with the encoder read at {COARSER:.3g}x its quantum ({quantum:.3g})")
