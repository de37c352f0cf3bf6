"""The input column's delay behind the encoder as the actuator's regression sees it: found
(``identify actuator --delay auto``) and checked on every actuator fit (``input_delay``).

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
makes the residual :data:`DELAY_RATIO` times smaller. The motor alone is modelled: the
check is the actuator's, not the chain's (whose reflected torque the motor equation lacks).
"""

from __future__ import annotations

import math

import numpy as np

from ..io import Log
from ..io.delay import DelayTuning, shifted, tune_delay
from .diagnostics import Check
from .regressors import motor_signals

__all__ = ["regression_delay", "delay_check", "DELAY_SAMPLES", "DELAY_RATIO"]

#: The check's limits: a shift of at least this many samples, making the residual at
#: least this many times smaller than at none.
DELAY_SAMPLES = 0.75
DELAY_RATIO = 1.1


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


def delay_check(found: DelayTuning, dt: float, *, undone: bool = False) -> Check:
    """The ``input_delay`` check (module notes).

    Parameters
    ----------
    found : DelayTuning
        :func:`regression_delay` of the log as fitted.
    dt : float
        Sample interval [s].
    undone : bool, optional
        ``found`` is the delay the fit undid (``--delay auto``): ok, with its value.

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
        message = (f"the residual is {ratio:.3g} times smaller with the current taken "
                   f"{1e3 * found.delay:.3g} ms later{edge}: the current column looks "
                   f"{'late' if found.delay > 0 else 'early'}; give --delay "
                   f"{found.delay:.3g} (or --delay auto)")
    return Check("input_delay", "warning" if message else "ok", found.delay,
                 DELAY_SAMPLES * dt, message)
