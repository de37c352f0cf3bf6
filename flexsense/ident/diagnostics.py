"""Named checks on every identification result: what the fit can stand behind.

Each check is ``ok``, ``warning`` (doubtful: the CLI prints a ``warning:`` line),
``failed`` (the result is not to be used: ``identify`` exits 4 with what to change) or
``skipped`` (it could not be computed on this log: its message says why). The
library returns the result with its :class:`Diagnostics` either way, as cvxpy returns a
problem with its status; :func:`flexsense.pipeline.identify_log` (the CLI and the batch
engine) refuses a failed one.

- ``fit_variation``: ``100 (1 − ‖r‖ / ‖y − ȳ‖)``, the fit on the fitted signal's
  variation (mean removed; the ``fit_percent`` of the result keeps the mean and reads
  81–97 % on any log). Failed at or below 0 (the model explains less than a constant),
  a warning below 50 %.
- ``negligible``: a stiffness or inertia below 1e-6 of the plant's value (a fit that lost
  the spring: ``2.34e-19 ± 2.8e-10``) fails.
- ``at_bound``: a friction or damping the bounded fit put at its bound 0, or below 1e-6 of
  the plant's value, or — a fit held positive through a logarithm, which runs towards 0
  without reaching it — with a standard error at least its value (the data wanted it
  negative, or show none): a warning.
- ``condition``: a condition number above 1e8: a warning.
- ``start_distance``: every free parameter of an iterative fit within 0.1 % of its start
  while the fit explains less than 90 % of the variation (a fit that did not move from a
  wrong start; one that starts right and fits well is fine): a warning.
- ``frf_agreement``: the median relative error (octaves weighted alike) between the log's
  measured frequency response and the identified plant's over the excited, coherent bins;
  above 8 %: a warning (a limit between what right plants reach on simulated logs and
  what a chain fitted with wrong inertias gives: docs/verdicts.md).
- ``excitation_lines``: the frequencies the input excites independently
  (:func:`flexsense.ident.frf.spectral_lines`), each two equations for the linear part of
  the model (J_m and B_m; k and c): when they give no more equations than that part has
  parameters, the fit is exactly determined at best and nothing in the log could show the
  model wrong: failed (a single sine: 1 line for 2 parameters).
- ``residual_information``: the independent samples the residual holds, from its
  spectrum (:func:`effective_samples`: a white residual holds N, one low-passed to a
  fraction β of the Nyquist band β N, a single sine under 10): fewer than 10 per model
  parameter, a warning (the intervals assume more information than the residuals hold);
  fewer than 2 per unknown, an initial state's included, failed (a single sine in a
  position loop, a log without excitation). An initial state is not counted against the
  warning: the log's first transient fixes it, not the residual's spread over the band. A count
  from the lag-1 autocorrelation would say nothing here: the fits low-pass what they fit,
  so neighbouring samples are alike whatever the log holds.
- ``rigid_reversals`` (the chain's, on a rigid-mode log): the motor reverses more than
  :data:`MAX_RIGID_REVERSALS` times (:func:`reversal_check`): a warning, the friction at
  the reversals biases the stiffness.
- ``input_delay`` (the actuator's): the current's shift that makes the regression's
  residual least (:mod:`flexsense.ident.input_delay`); a shift of 0.75 samples or more
  that makes it 1.1× smaller or more: a warning (the current column is late or early).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..records import Record, plain

__all__ = ["Check", "Diagnostics", "FitFigures", "diagnose", "direction_check", "effective_samples",
           "frf_check", "reversal_check", "STATUSES", "MAX_RIGID_REVERSALS"]

STATUSES = ("ok", "warning", "failed", "skipped")
#: The limits of the checks (module notes).
FIT_FAILED, FIT_WARNING = 0.0, 50.0
NEGLIGIBLE = 1e-6
CONDITION_WARNING = 1e8
START_DISTANCE, START_FIT = 1e-3, 90.0
FRF_WARNING = 0.08
EFFECTIVE_PER_PARAMETER, EFFECTIVE_FAILED = 10.0, 2.0
_MUST_BE_POSITIVE = ("stiffness", "inertias", "inertia")
_BOUNDED = ("viscous_friction", "coulomb_friction", "damping", "ground_damping")


@dataclass(frozen=True)
class Check(Record):
    """One named check.

    Attributes
    ----------
    name : str
    status : {"ok", "warning", "failed", "skipped"}
    value : float
        What was measured.
    limit : float
        The limit it was held against.
    message : str
        What it means and what to change (empty when ok; why, when skipped).
    """

    name: str
    status: str
    value: float
    limit: float
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain data.

        Returns
        -------
        dict
        """
        return {"name": self.name, "status": self.status, "value": plain(self.value),
                "limit": plain(self.limit), "message": self.message}


@dataclass(frozen=True)
class Diagnostics(Record):
    """The checks of one result.

    Attributes
    ----------
    checks : tuple of Check
    """

    checks: tuple[Check, ...] = ()

    @property
    def failed(self) -> tuple[Check, ...]:
        """The failed checks."""
        return tuple(c for c in self.checks if c.status == "failed")

    @property
    def warnings(self) -> tuple[Check, ...]:
        """The doubtful checks."""
        return tuple(c for c in self.checks if c.status == "warning")

    @property
    def skipped(self) -> tuple[Check, ...]:
        """The checks that could not be computed on this log."""
        return tuple(c for c in self.checks if c.status == "skipped")

    def with_check(self, *checks: Check) -> Diagnostics:
        """These checks and more.

        Parameters
        ----------
        *checks : Check

        Returns
        -------
        Diagnostics
        """
        return Diagnostics(self.checks + checks)

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``diagnostics`` object: every check, and the names of the failed,
        doubtful and skipped ones.

        Returns
        -------
        dict
        """
        return {"checks": [c.to_dict() for c in self.checks],
                "failed": [c.name for c in self.failed],
                "warnings": [c.name for c in self.warnings],
                "skipped": [c.name for c in self.skipped]}


def _values(v: Any) -> tuple[float, ...]:
    if hasattr(v, "positive"):
        return float(v.positive), float(v.negative)
    return tuple(float(x) for x in v) if isinstance(v, tuple) else (float(v),)


@dataclass(frozen=True)
class FitFigures:
    """What a fit gives its checks (:func:`diagnose`).

    Attributes
    ----------
    measured, model : ndarray or None
        The fitted signal and the model's (None: no fit checks).
    condition_number : float
    n_parameters : int
        The model's unknowns of the fit (the effective samples per parameter's warning).
    n_unknowns : int, optional
        Every unknown, an initial state's included (the failure: a residual with fewer
        independent samples than twice these fits nothing); default ``n_parameters``.
    """

    measured: np.ndarray | None
    model: np.ndarray | None
    condition_number: float
    n_parameters: int
    n_unknowns: int | None = None


def _fit_checks(figures: FitFigures) -> tuple[list[Check], float]:
    """``fit_variation`` and ``residual_information`` of a fit's residual (none without a
    fitted signal), and the fit's percentage (NaN without)."""
    measured, model = figures.measured, figures.model
    n_parameters, n_unknowns = figures.n_parameters, figures.n_unknowns
    checks: list[Check] = []
    fit = math.nan
    if measured is not None and model is not None and measured.size > 1:
        r = measured - model
        spread = float(np.linalg.norm(measured - measured.mean()))
        fit = 100.0 * (1.0 - float(np.linalg.norm(r)) / spread) if spread > 0 else -math.inf
        status = "failed" if fit <= FIT_FAILED else "warning" if fit < FIT_WARNING else "ok"
        checks.append(Check("fit_variation", status, fit, FIT_WARNING if status != "failed"
                            else FIT_FAILED, "" if status == "ok" else
                            f"the model explains {fit:.1f} % of the fitted signal's variation "
                            f"(mean removed): excite more, check the plant's structure or "
                            f"start from better values"))
        effective = effective_samples(r)
        per = effective / max(n_parameters, 1)
        every = n_parameters if n_unknowns is None else n_unknowns
        failed = effective / max(every, 1) < EFFECTIVE_FAILED
        status = "failed" if failed else "warning" if per < EFFECTIVE_PER_PARAMETER else "ok"
        checks.append(Check("residual_information", status,
                            effective / max(every, 1) if failed else per,
                            EFFECTIVE_FAILED if failed else EFFECTIVE_PER_PARAMETER,
                            "" if status == "ok" else
                            f"the residual's spectrum holds {effective:.0f} independent "
                            f"samples for {every if failed else n_parameters} "
                            f"{'unknowns' if failed else 'parameters'}: the intervals assume "
                            f"more information than the log gives; take a longer log or "
                            f"excite more frequencies"))
    return checks, fit


def diagnose(parameters: Mapping[str, Any], reference: Mapping[str, Any], figures: FitFigures,
             *, start: Mapping[str, Any] | None = None, bounded: tuple[str, ...] = (),
             frf: Check | None = None, excitation: tuple[int, int] | None = None,
             log_scale_stderr: Mapping[str, Any] | None = None) -> Diagnostics:
    """The checks of the module notes.

    Parameters
    ----------
    parameters : mapping
        The estimates (names as in the plant file).
    reference : mapping
        The plant's values of the same names (the scale of ``negligible``).
    figures : FitFigures
    start : mapping, optional
        Where an iterative fit started (``start_distance``).
    bounded : tuple of str, optional
        Parameters held at >= 0 by the fit (``at_bound``).
    frf : Check, optional
        The ``frf_agreement`` check (:func:`frf_check`).
    excitation : (int, int), optional
        The input's :func:`flexsense.ident.frf.spectral_lines` and the fit's dynamic
        parameters (``excitation_lines``).
    log_scale_stderr : mapping, optional
        The standard errors of ``bounded`` parameters that the fit holds positive through
        a logarithm: such a fit never reaches 0, it runs towards it, and its interval
        (the logarithm's, mapped back) shrinks with the value. One whose standard error is
        at least its value is at its bound (``at_bound``).

    Returns
    -------
    Diagnostics
    """
    condition_number = figures.condition_number
    checks = []
    if excitation is not None:
        lines, dynamic = excitation
        short = 2 * lines <= dynamic
        checks.append(Check(
            "excitation_lines", "failed" if short else "ok", float(lines), dynamic / 2,
            f"the current excites {lines} frequenc{'y' if lines == 1 else 'ies'}: "
            f"{2 * lines} equations for {dynamic} dynamic parameters, nothing to check the "
            f"model by; excite more frequencies (a multisine or a broadband signal: flexsense "
            f"excite)" if short else ""))
    fit_checks, fit = _fit_checks(figures)
    checks += fit_checks
    worst, where = math.inf, ""
    for name, value in parameters.items():
        if name not in _MUST_BE_POSITIVE or name not in reference:
            continue
        for i, (v, ref) in enumerate(zip(_values(value), _values(reference[name]))):
            ratio = abs(v) / ref if ref > 0 else math.inf
            if ratio < worst:
                worst, where = ratio, f"{name}[{i}] = {v:.3g} (the plant's {ref:.3g})"
    if where:
        bad = worst < NEGLIGIBLE
        checks.append(Check("negligible", "failed" if bad else "ok", worst, NEGLIGIBLE,
                            f"{where} is negligible: the log does not show it; excite the "
                            f"chain (or its motor) where it acts" if bad else ""))
    def on_bound(name: str, value: Any) -> bool:  # exactly 0, or negligible beside the plant's
        refs = _values(reference[name]) if name in reference else ()
        spread = _values((log_scale_stderr or {}).get(name, ()))
        return any(v == 0.0 or (i < len(refs) and abs(v) < NEGLIGIBLE * refs[i])
                   or (i < len(spread) and spread[i] >= abs(v))
                   for i, v in enumerate(_values(value)))

    at_zero = [name for name, value in parameters.items()
               if name in bounded and name in _BOUNDED and on_bound(name, value)]
    checks.append(Check("at_bound", "warning" if at_zero else "ok", float(len(at_zero)), 0.0,
                        f"{', '.join(at_zero)} at the bound 0, or run towards it with an "
                        f"interval that reaches it (the data wanted it negative or do not "
                        f"show it: a model error, a friction traded for another, or the "
                        f"current and the encoder sampled out of step); check the friction "
                        f"model (--no-coulomb, --friction) or excite a wider speed range"
                        if at_zero else ""))
    cond_bad = not condition_number <= CONDITION_WARNING
    checks.append(Check("condition", "warning" if cond_bad else "ok", condition_number,
                        CONDITION_WARNING, f"condition number {condition_number:.3g}: the "
                        f"parameters are nearly interchangeable in this log" if cond_bad else ""))
    if start is not None:
        moves = [abs(math.log(v / s)) for name, value in parameters.items() if name in start
                 for v, s in zip(_values(value), _values(start[name])) if v > 0 and s > 0]
        if moves:
            moved = max(moves)
            still = moved < START_DISTANCE and not fit >= START_FIT
            checks.append(Check("start_distance", "warning" if still else "ok", moved,
                                START_DISTANCE, "every parameter is within 0.1 % of its start: "
                                "the fit did not move; start elsewhere" if still else ""))
    if frf is not None:
        checks.append(frf)
    return Diagnostics(tuple(checks))


def effective_samples(residual: np.ndarray) -> float:
    """The independent samples a residual holds, from its periodogram: ``4 (Σ S)² / Σ S²``
    over the bins of its Hann-windowed spectrum (each bin two degrees of freedom, less the
    periodogram's own scatter, which doubles Σ S²), at most N.

    Parameters
    ----------
    residual : ndarray, shape (N,)

    Returns
    -------
    float
        N for a white residual, β N for one that holds a fraction β of the band, under
        10 for a single sine (its window's main lobe counted as noise would be); N for a
        residual that is constant (nothing to count against).

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense.ident.diagnostics import effective_samples
    >>> round(effective_samples(np.sin(0.3 * np.arange(4096))))
    9
    """
    r = np.asarray(residual, dtype=float).ravel()
    n = r.size
    x = (r - r.mean()) * np.hanning(n)
    spectrum = np.abs(np.fft.rfft(x)[1:]) ** 2
    total = float(spectrum.sum())
    if n < 4 or not total > 0:
        return float(n)
    return float(min(n, 4.0 * total**2 / float(spectrum @ spectrum)))


def frf_check(error: float | None) -> Check:
    """The ``frf_agreement`` check of an agreement error (module notes).

    Parameters
    ----------
    error : float or None
        :func:`flexsense.ident.agreement.agreement` of the identified plant; None (it found
        nothing to compare): the check is skipped, saying why.

    Returns
    -------
    Check
    """
    if error is None:
        return Check("frf_agreement", "skipped", math.nan, FRF_WARNING, SKIPPED_FRF)
    bad = error > FRF_WARNING
    return Check("frf_agreement", "warning" if bad else "ok", error, FRF_WARNING,
                 f"the identified plant's frequency response is {100 * error:.0f} % off the "
                 f"log's (median over the excited, coherent bins): check its structure "
                 f"(flexsense frf)" if bad else "")


#: A residual that differs between the directions of motion by more than this many standard
#: errors, and by more than :data:`DIRECTION_SHARE` of its RMS, is a ``direction_residual``
#: warning.
DIRECTION_SIGMAS, DIRECTION_SHARE = 2.5, 0.2


def direction_check(residual: np.ndarray, direction: np.ndarray) -> Check:
    """``direction_residual``: half the difference of the residual's mean moving positive
    and moving negative (a friction by direction the model leaves out shows as such a step),
    against its standard error (the residual's independent samples counted from its
    spectrum, :func:`effective_samples`, shared by the two sides).

    Parameters
    ----------
    residual : ndarray, shape (N,)
        Measured less model, in the fitted signal's units.
    direction : ndarray, shape (N,)
        The sign of the speed at the same samples.

    Returns
    -------
    Check
        ``skipped`` when the motor hardly moves one way.
    """
    r = np.asarray(residual, dtype=float)
    d = np.asarray(direction)
    up, down = d > 0, d < 0
    if min(up.sum(), down.sum()) < 0.05 * r.size:
        return Check("direction_residual", "skipped", math.nan, DIRECTION_SIGMAS,
                     "the motor hardly moves one of the two ways")
    step = 0.5 * float(r[up].mean() - r[down].mean())
    rms = float(np.sqrt(np.mean(r**2)))
    independent = effective_samples(r)
    se = 0.5 * rms * math.sqrt(1 / (independent * up.mean()) + 1 / (independent * down.mean()))
    ratio = abs(step) / se if se > 0 else math.inf
    bad = ratio > DIRECTION_SIGMAS and abs(step) > DIRECTION_SHARE * rms
    return Check("direction_residual", "warning" if bad else "ok", ratio, DIRECTION_SIGMAS,
                 f"the residual is {2 * step:.3g} higher moving positive than negative "
                 f"({ratio:.0f} standard errors, {100 * abs(step) / rms:.0f} % of its RMS): "
                 f"a friction that depends on the direction of motion is left out of the "
                 f"model; fit the Coulomb friction (without --no-coulomb) or per direction "
                 f"(--friction asymmetric)" if bad else "")


#: A rigid-mode log whose motor reverses more often than this is a ``rigid_reversals``
#: warning (a stop, or one way and back, is allowed).
MAX_RIGID_REVERSALS = 2


def reversal_check(velocity: np.ndarray) -> Check:
    """``rigid_reversals``: how often the motor reverses in a rigid-mode log (the sign
    changes of its filtered velocity). Such a log shows the springs only as the small
    compliance of a chain moving as one body, and the Coulomb friction at each reversal —
    stiction, a sign that switches within a sample — is of its size, so it biases the
    stiffness by several per cent whatever the intervals say.

    Parameters
    ----------
    velocity : ndarray, shape (N,)
        The motor's filtered velocity [rad/s].

    Returns
    -------
    Check
    """
    s = np.sign(np.asarray(velocity, dtype=float))
    s = s[s != 0]
    reversals = int(np.count_nonzero(s[1:] != s[:-1]))
    bad = reversals > MAX_RIGID_REVERSALS
    return Check("rigid_reversals", "warning" if bad else "ok", float(reversals),
                 float(MAX_RIGID_REVERSALS),
                 f"the motor reverses {reversals} times in this rigid-mode log: the Coulomb "
                 f"friction at each reversal biases the stiffness, which such a log shows "
                 f"only as a small compliance; record it at constant speed with the "
                 f"excitation on top (a position loop with a velocity offset: flexsense "
                 f"simulate --loop position --speed RAD_S shows how)" if bad else "")


#: Why a frequency-response agreement could not be computed.
SKIPPED_FRF = ("fewer than 3 excited bins of the log's frequency response have a coherence "
               "above 0.9 (or the log is shorter than two averaging segments): too little to "
               "compare")
