"""Change detection on a parameter's series over windows or logs: a two-sided CUSUM of the
values standardised by their own intervals, with a threshold set by the false-alarm rate
per window that the user states.

Each window's identification gives a value x_i and its standard error s_i. The first
``baseline`` usable windows set the reference: their weighted mean μ₀ and the scatter
between windows that the intervals do not account for, τ² (the DerSimonian–Laird
estimate: the excess of the weighted squared deviations over what the s_i allow). Every
later window is standardised, z_i = (x_i − μ₀) / √(s_i² + τ² + var μ₀), so a window with a
wide interval moves the detector little. The two-sided CUSUM (Page 1954),
S⁺_i = max(0, S⁺_{i−1} + z_i − k) and S⁻_i = max(0, S⁻_{i−1} − z_i − k), raises an alarm
when either exceeds h; k = ½ makes it quickest for shifts of about one standard deviation.
h is solved from Siegmund's approximation of the in-control average run length,
ARL = (e^{2kb} − 2kb − 1) / (2k²) with b = h + 1.166 for each side, so that the two sides
together raise a false alarm once in 1/rate windows on average.

After an alarm the detector starts again: the next ``baseline`` usable windows are the new
reference, so a change that goes on (a drift) alarms again, and a step alarms once.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..errors import ConfigError
from ..records import Record

__all__ = ["Alarm", "cusum_threshold", "detect_changes", "DRIFT", "DEFAULT_RATE",
           "DEFAULT_BASELINE"]

#: The CUSUM's reference value k, in standard deviations of a window's value.
DRIFT = 0.5
#: The false-alarm rate per window a monitor states unless told otherwise.
DEFAULT_RATE = 1e-3
#: Usable windows that set the reference before the detector runs (and after each alarm).
DEFAULT_BASELINE = 5


@dataclass(frozen=True)
class Alarm(Record):
    """A change found in one parameter's series.

    Attributes
    ----------
    parameter : str
    window : int
        The index of the window at which the alarm was raised.
    start : int
        The index of the change's first window: where the windows since the reference
        began, to ``window``, split into the two levels that differ most for their
        weights (the likelihood ratio of one shift).
    before, after : float
        The weighted means of the windows before ``start`` and from ``start`` to
        ``window``.
    sigmas : float
        How sure: the shift over its standard error (both means', each window's scatter τ
        included).
    direction : {"up", "down"}
    context : str
        What else may explain it (a change it follows that moves this parameter's
        identification), or "".
    """

    parameter: str
    window: int
    start: int
    before: float
    after: float
    sigmas: float
    direction: str
    context: str = ""

    @property
    def relative(self) -> float:
        """The shift as a fraction of the reference value."""
        return (self.after - self.before) / self.before if self.before else math.inf


def cusum_threshold(rate: float, drift: float = DRIFT) -> float:
    """The threshold h of a two-sided CUSUM whose in-control average run length is
    1/``rate`` windows (Siegmund's approximation, module notes).

    Parameters
    ----------
    rate : float
        False alarms per window, in (0, 0.5).
    drift : float, optional
        The reference value k > 0.

    Returns
    -------
    float

    Raises
    ------
    ConfigError
        A rate outside (0, 0.5) or a drift that is not positive.

    Examples
    --------
    >>> from flexsense.pipeline.changes import cusum_threshold
    >>> round(cusum_threshold(1e-3), 2)
    5.75
    """
    if not 0.0 < rate < 0.5:
        raise ConfigError(f"rate: expected a false-alarm rate per window in (0, 0.5), found "
                          f"{rate!r}")
    if not drift > 0:
        raise ConfigError(f"drift: expected a positive reference value, found {drift!r}")
    target = 2.0 / rate  # each side's run length: the two sides alarm twice as often

    def excess(h: float) -> float:  # log ARL − log target, in logs: no overflow
        b = 2 * drift * (h + 1.166)
        grows = math.log(math.expm1(b) - b) if b < 30 else b + math.log1p(-(b + 1) * math.exp(-b))
        return grows - math.log(2 * drift ** 2) - math.log(target)

    return float(scipy.optimize.brentq(excess, 1e-6, 1e3))


def _reference(x: np.ndarray, s: np.ndarray) -> tuple[float, float, float]:
    """The weighted mean of ``x``, the between-window variance τ² (DerSimonian–Laird) and
    the mean's variance with it."""
    w = 1.0 / s ** 2
    mean = float(np.sum(w * x) / np.sum(w))
    q = float(np.sum(w * (x - mean) ** 2))
    denominator = float(np.sum(w) - np.sum(w ** 2) / np.sum(w))
    tau2 = max(0.0, (q - (x.size - 1)) / denominator) if denominator > 0 else 0.0
    w_all = 1.0 / (s ** 2 + tau2)
    mean = float(np.sum(w_all * x) / np.sum(w_all))
    return mean, tau2, float(1.0 / np.sum(w_all))


def detect_changes(parameter: str, values: Sequence[float], stderrs: Sequence[float], *,
                   rate: float = DEFAULT_RATE, baseline: int = DEFAULT_BASELINE,
                   drift: float = DRIFT) -> tuple[Alarm, ...]:
    """The changes in one parameter's series (module notes).

    Parameters
    ----------
    parameter : str
        Its name, for the alarms.
    values, stderrs : sequence of float, length W
        Each window's value and standard error; NaN marks a window that is not used
        (failed or not checked), which the detector steps over.
    rate : float, optional
        False alarms per window.
    baseline : int, optional
        Usable windows that set the reference, at least 2.
    drift : float, optional
        The CUSUM's reference value k.

    Returns
    -------
    tuple of Alarm
        In the order raised; none when fewer than ``baseline`` + 1 windows are usable.

    Raises
    ------
    ConfigError
        A baseline below 2, series of different lengths, or a rate or drift out of range.
    """
    if baseline < 2:
        raise ConfigError(f"baseline: expected at least 2 windows, found {baseline}")
    x, s = np.asarray(values, dtype=float), np.asarray(stderrs, dtype=float)
    if x.shape != s.shape or x.ndim != 1:
        raise ConfigError(f"{parameter}: expected values and standard errors of one length, "
                          f"found {x.shape} and {s.shape}")
    h = cusum_threshold(rate, drift)
    usable = [i for i in range(x.size) if np.isfinite(x[i]) and np.isfinite(s[i]) and s[i] > 0]
    alarms: list[Alarm] = []
    at = 0
    while at + baseline < len(usable):
        ref = usable[at:at + baseline]
        later = usable[at + baseline:]
        raised = _run(x, s, ref, later, h, drift)
        if raised is None:
            break
        window, up = raised
        _, tau2, _ = _reference(x[[i for i in usable[at:] if i < window]],
                                s[[i for i in usable[at:] if i < window]])
        alarms.append(_alarm(parameter, x, s, usable[at:], window, up, tau2))
        at = usable.index(window) + 1
    return tuple(alarms)


def _run(x: np.ndarray, s: np.ndarray, before: list[int], later: list[int], h: float,
         drift: float) -> tuple[int, bool] | None:
    """The first alarm over ``later`` (its window and whether upward), or None.
    Self-starting: each window is standardised against the reference of every usable
    window before it (``before`` and the ones of ``later`` already passed), so that the
    reference's own error is not a shift the CUSUM accumulates, and the scatter τ² is
    learnt as the windows come (intervals that understate it raise fewer false alarms; a
    change that the windows before it already show in part is found later)."""
    seen = list(before)
    high = low = 0.0
    for i in later:
        mean, tau2, var_mean = _reference(x[seen], s[seen])
        z = (x[i] - mean) / math.sqrt(s[i] ** 2 + tau2 + var_mean)
        high, low = max(0.0, high + z - drift), max(0.0, low - z - drift)
        if high > h or low > h:
            return i, high > h
        seen.append(i)
    return None


def _alarm(parameter: str, x: np.ndarray, s: np.ndarray, usable: list[int], window: int,
           up: bool, tau2: float) -> Alarm:
    """The alarm record: where the change began — the split of the usable windows up to
    ``window`` whose two sides differ most for their weights (the likelihood ratio of one
    shift; the CUSUM's last return to zero only bounds it) — and the levels either side."""
    part = [i for i in usable if i <= window]
    best = (-1.0, window, 0.0, 0.0, 1.0)
    for k in range(1, len(part)):
        old, new = part[:k], part[k:]
        w_old, w_new = 1.0 / (s[old] ** 2 + tau2), 1.0 / (s[new] ** 2 + tau2)
        before = float(np.sum(w_old * x[old]) / np.sum(w_old))
        after = float(np.sum(w_new * x[new]) / np.sum(w_new))
        var = 1.0 / float(np.sum(w_old)) + 1.0 / float(np.sum(w_new))
        if (after - before) ** 2 / var > best[0]:
            best = ((after - before) ** 2 / var, part[k], before, after, var)
    score, start, before, after, _ = best
    return Alarm(parameter, window, start, before, after, math.sqrt(score),
                 "up" if up else "down")
