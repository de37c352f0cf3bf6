"""The input column's delay behind the encoder: found (``identify actuator --delay auto``)
and checked on every actuator fit and every chain model fit (``input_delay``).

A current logged ``d`` seconds after the encoder it drove (drives often log them from
different tasks) biases the fit without any other sign: 2 ms at 1 kHz gave B_m +53 % and
F_c +28 % with a good fit line. The motor equation ``k_t i = J_m θ̈ + B_m θ̇ + F_c sign θ̇ +
offset`` (:mod:`.actuator`) fits best where the current lines up with the motion, so the
residual of its least squares, with the filtered current shifted by ``s`` samples
(:func:`flexsense.io.delay.shifted`), is least at ``s = d / dt``. The cost minimised by
:func:`flexsense.io.delay.tune_delay` is the Gaussian negative log-likelihood per sample
``½ log(RSS(s) / n)``, the normal equations' Gram formed once (each shift costs two dot
products of the log's length).

Measured: a simulated closed-loop Table I actuator log with its current 1, 2, 5 samples
late has its residual 40×, 152×, 683× smaller at the right shift than at none; on the real
EMPS axis the least lies at −0.33 samples (the residual 22 % larger one sample either
way), so the check warns only for a shift of at least :data:`DELAY_SAMPLES` samples that
makes the residual :data:`DELAY_RATIO` times smaller. The motor alone is modelled
here; the chain's output-error fit probes its own residual (:func:`probed_delay`):
refitted from its optimum with the current shifted half a sample either way, the vertex of
the parabola through the three costs is the delay the log prefers (where it lies at the
probe's reach and would warn, it is refined over whole samples: :func:`refined_delay`),
and the same limits decide whether it warns. Below them the delay is one the fit cannot be
asked to undo (a fraction of a sample, as on most drives), and how far the parameters move
toward it is an allowance in their standard errors.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..errors import IdentificationError
from ..io import Log
from ..io.delay import DelayTuning, shifted, tune_delay
from ..records import Finding
from .diagnostics import Check
from .output_error import OutputErrorFit
from .regressors import motor_signals

__all__ = ["regression_delay", "probed_delay", "delay_check", "chain_delay_allowance", "DELAY_SAMPLES", "DELAY_RATIO",
           "refined_delay", "PROBE_SAMPLES", "PROBE_REACH", "SEARCH_SAMPLES"]

#: The check's limits: a shift of at least this many samples, making the residual at
#: least this many times smaller than at none.
DELAY_SAMPLES = 0.75
DELAY_RATIO = 1.1
#: The chain fit's probe: the current shifted by ± this many samples; its parabola's
#: vertex is taken within ± :data:`PROBE_REACH` samples (beyond: at the bound).
PROBE_SAMPLES, PROBE_REACH = 0.5, 1.5
#: A preferred delay at the probe's reach is refined (:func:`refined_delay`) within
#: ± this many samples.
SEARCH_SAMPLES = 5


def regression_delay(log: Log, bandwidth: float) -> DelayTuning:
    """The input's delay that minimises the motor equation's residual (module notes).

    Parameters
    ----------
    log : Log
        An actuator's log (its first rows suffice).
    bandwidth : float
        The regression's zero-phase low-pass [rad/s].

    Returns
    -------
    DelayTuning
        ``delay`` [s], ``log_likelihood`` and ``gain`` per sample of the Gaussian residual.

    Raises
    ------
    IdentificationError
        A log too short for the band (:func:`.motor_signals`).
    """
    sig = motor_signals(log, bandwidth)
    a = np.column_stack([sig.acceleration, sig.velocity, sig.friction_sign,
                         np.ones(sig.n_samples)])
    # scaled columns: the Gram's solve does not meet the units' spread
    scale = np.maximum(np.sqrt(np.mean(a * a, axis=0)), 1e-300)
    a = a / scale
    gram = a.T @ a
    n = sig.n_samples

    def cost(samples: float) -> float:
        b = shifted(sig.current, samples)
        atb = a.T @ b
        x = np.linalg.lstsq(gram, atb, rcond=None)[0]
        rss = max(float(b @ b - atb @ x), 1e-12 * float(b @ b), 1e-300)  # rounding's floor
        return 0.5 * math.log(rss / n)

    return tune_delay(cost, log.dt)


def _vertex(lo: float, mid: float, hi: float, h: float, reach: float
            ) -> tuple[float, float, bool]:
    """The least of the parabola through costs at −h, 0, +h: where (within ± reach, or
    toward the better side at the reach where the costs have no least), its cost, and
    whether it lies at the reach."""
    slope, curvature = (hi - lo) / (2 * h), (lo - 2 * mid + hi) / (2 * h * h)
    shift = -slope / (2 * curvature) if curvature > 0 else math.copysign(reach, -slope)
    at_bound = abs(shift) >= reach
    shift = max(-reach, min(reach, shift))
    return shift, min(mid + slope * shift + curvature * shift * shift, lo, mid, hi), at_bound


def probed_delay(costs: tuple[float, float, float], dt: float) -> DelayTuning:
    """The delay at the vertex of the parabola through a fit's costs with the input shifted
    by −h, 0 and +h samples (h = :data:`PROBE_SAMPLES`), within ± :data:`PROBE_REACH`
    samples (module notes).

    Parameters
    ----------
    costs : tuple of float
        The negative log-likelihood per sample at the three shifts.
    dt : float
        Sample interval [s].

    Returns
    -------
    DelayTuning
        ``at_bound`` where the vertex lies beyond the reach, or the costs have no
        minimum between the shifts (then the better shift's side).

    Examples
    --------
    >>> from flexsense.ident.input_delay import probed_delay
    >>> found = probed_delay((1.45, 1.0, 1.05), 1e-3)  # (s - 0.2)² + 0.96
    >>> round(found.delay * 1e3, 6), round(found.gain, 6)
    (0.2, 0.04)
    """
    shift, least, at_bound = _vertex(*costs, PROBE_SAMPLES, PROBE_REACH)
    return DelayTuning(delay=shift * dt, log_likelihood=-least, gain=max(costs[1] - least, 0.0),
                       at_bound=at_bound, evaluations=3)


def refined_delay(cost: Callable[[float], float], found: DelayTuning, dt: float
                  ) -> DelayTuning:
    """:func:`probed_delay`'s delay where it lies at the probe's reach, refined: whole-sample
    shifts walked in its direction while the cost falls (at most :data:`SEARCH_SAMPLES`),
    then the vertex of the parabola through the least one and its neighbours (module
    notes). A walk whose first step costs more than no shift keeps ``found``.

    Parameters
    ----------
    cost : callable
        ``cost(shift)``: the negative log-likelihood per sample with the input shifted by
        ``shift`` samples (``inf`` where the fit is refused).
    found : DelayTuning
        :func:`probed_delay`'s, about no shift.
    dt : float
        Sample interval [s].

    Returns
    -------
    DelayTuning
        Its ``gain`` over no shift; ``at_bound`` where the walk ended at
        :data:`SEARCH_SAMPLES`.

    Examples
    --------
    >>> from flexsense.ident.input_delay import probed_delay, refined_delay
    >>> cost = lambda s: (s - 2.4) ** 2  # least at 2.4 samples, past the probe's reach
    >>> first = probed_delay((cost(-0.5), cost(0.0), cost(0.5)), 1e-3)
    >>> round(first.delay * 1e3, 2), round(refined_delay(cost, first, 1e-3).delay * 1e3, 2)
    (1.5, 2.4)
    """
    zero = -found.log_likelihood + found.gain  # the cost at no shift, which found holds
    way = 1.0 if found.delay > 0 else -1.0
    walked = [zero, cost(way)]
    while len(walked) <= SEARCH_SAMPLES and walked[-1] < walked[-2]:
        walked.append(cost(way * len(walked)))
    best = int(np.argmin(walked))
    if best == 0:
        return found
    ends = best == len(walked) - 1  # the walk's last step: at its bound
    shift, least = float(best), walked[best]
    if not ends:
        step, least, _ = _vertex(walked[best - 1], walked[best], walked[best + 1], 1.0, 1.0)
        shift += step
    return DelayTuning(delay=way * shift * dt, log_likelihood=-least,
                       gain=max(zero - least, 0.0), at_bound=ends,
                       evaluations=found.evaluations + len(walked) - 1)


def delay_check(found: DelayTuning, dt: float, *, undone: bool = False,
                chain: bool = False) -> Check:
    """The ``input_delay`` check (module notes).

    Parameters
    ----------
    found : DelayTuning
        :func:`regression_delay` (or the chain fit's :func:`probed_delay`) of the log as
        fitted.
    dt : float
        Sample interval [s].
    undone : bool, optional
        ``found`` is the delay the fit undid (``--delay auto``): ok, with its value.
    chain : bool, optional
        The chain's fit: no ``--delay auto`` to suggest. A plant whose chain is off (its
        inertias, a lag it lacks; for the actuator, a resonance it lacks) also moves the
        residual's least, so the message names both causes.

    Returns
    -------
    Check
        ``value``: the delay found [s]; ``limit``: :data:`DELAY_SAMPLES` samples [s].
    """
    ratio = math.exp(2.0 * found.gain)
    late = abs(found.delay) >= DELAY_SAMPLES * dt and ratio >= DELAY_RATIO
    message = ""
    if late and not undone:
        edge = " (the edge of the search)" if found.at_bound else ""
        looks = f"the current column looks {'late' if found.delay > 0 else 'early'}"
        advice = (f"{looks}, or the plant's chain is off (its inertias, a lag it lacks: "
                  f"compare flexsense frf); if the drive logs its current so, give --delay "
                  f"{found.delay:.3g}" if chain else
                  f"{looks}, or the motor is not alone (a resonance in the band: compare "
                  f"flexsense frf); if the drive logs its current so, give --delay "
                  f"{found.delay:.3g} (or --delay auto)")
        message = (f"the residual is {ratio:.3g} times smaller with the current taken "
                   f"{1e3 * found.delay:.3g} ms later{edge}: {advice}")
    return Check("input_delay", "warning" if message else "ok", found.delay,
                 DELAY_SAMPLES * dt, message)


def chain_delay_allowance(refit: Callable[[float], OutputErrorFit], fit: OutputErrorFit,
                          nq: int, dt: float, reversals: Check | None
                          ) -> tuple[np.ndarray, Check, Finding]:
    """The ``input_delay`` check of the chain's output-error fit, and how far each
    log-scale moves toward the delay its residual prefers (:func:`probed_delay`: the fit
    refitted from its optimum with the current half a sample later and earlier); zeros,
    and the check skipped, where a shifted fit is refused, or on a rigid-mode log whose
    motor reverses (``reversals`` a warning: the friction's switch at each reversal, which
    no model has right, is what a shifted current then fits). Every output's residual
    counts: the cost is the likelihood with an unknown noise level per output.

    Parameters
    ----------
    refit : callable
        ``refit(late)``: the fit with the current taken ``late`` seconds later.
    fit : OutputErrorFit
        The fit at no shift.
    nq : int
        The log-scales' count.
    dt : float
        The sample interval [s].
    reversals : Check or None
        The ``rigid_reversals`` check of a rigid-mode log.

    Returns
    -------
    allowance : ndarray, shape (nq,)
    check : Check
        ``input_delay``.
    note : Finding
        ``delay``: what the standard errors hold.
    """
    h = PROBE_SAMPLES * dt
    if reversals is not None and reversals.status == "warning":
        return _without_delay(nq, dt, "the motor reverses on a rigid-mode log: the "
                                      "friction at the reversals is not told from a delay")
    try:
        early, late = refit(-h), refit(h)
    except IdentificationError as exc:
        return _without_delay(nq, dt, f"the fit with the current shifted half a sample "
                                      f"was refused ({exc})")

    def cost(f: OutputErrorFit) -> float:
        return 0.5 * float(np.sum(np.log(np.maximum(f.squares, 1e-300) / f.kept)))

    def cost_at(samples: float) -> float:  # a shift the fit refuses is no candidate
        try:
            return cost(refit(samples * dt))
        except IdentificationError:
            return math.inf
    found = probed_delay((cost(early), cost(fit), cost(late)), dt)
    if found.at_bound and delay_check(found, dt, chain=True).status == "warning":
        found = refined_delay(cost_at, found, dt)  # past the probe's reach
    slope = (late.z[:nq] - early.z[:nq]) / (2 * h)
    note = Finding("delay", f"standard errors hold the delay's allowance: the residual is "
                   f"least with the current {1e3 * found.delay:.3g} ms later (the fit "
                   f"refitted half a sample either way)")
    return np.abs(slope * found.delay), delay_check(found, dt, chain=True), note


def _without_delay(nq: int, dt: float, why: str) -> tuple[np.ndarray, Check, Finding]:
    """No delay's allowance, its note, and the ``input_delay`` check skipped."""
    return (np.zeros(nq), Check("input_delay", "skipped", math.nan, DELAY_SAMPLES * dt, why),
            Finding("delay", f"standard errors without the delay's allowance: {why}"))
