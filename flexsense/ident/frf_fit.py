"""The multi-mass model fitted to a measured frequency response: where the resonances and
anti-resonances lie, and how sharp they are, give the chain's stiffness and damping without
a good guess; the result starts the output-error fit (:mod:`.model`).

The model is the plant's dynamic stiffness ``Z(ω) = K − ω² M + jω D`` (the matrices of
:class:`flexsense.plant.symbolic.SymbolicPlant`), whose solve ``Z X = e_0 k_t`` gives the
response of every degree of freedom to the motor's input: the motor's position, a chain
encoder's ``position_j`` and, through the spring's ``k_j + jω c_j``, a transducer's
``shaft_torque_j``. The unknowns are the log-scales of :mod:`.unknowns` (the same as the
output-error fit's); the actuator is taken from the plant. CasADi gives the responses and
their derivatives, one compiled function mapped over the bins.

The residual of a bin is the complex logarithm of the model's response over the measured
one (its real part the log-magnitude ratio, its imaginary part the phase difference), so a
resonance 40 dB above an anti-resonance counts alike, weighted by
``γ²/(1 − γ²)`` (the inverse variance of a Welch estimate's log, up to the number of
averages; capped at :data:`MAX_WEIGHT`) and by ``Δω/ω`` (every octave alike). Bins count
where the input has content (:attr:`.frf.FrequencyResponse.excited`), the coherence exceeds
:data:`MIN_COHERENCE` and the frequency stays below :data:`TOP_FRACTION` of the sampling
rate; a held input's zero-order hold (half a sample of delay and ``sinc(ωT/2)``) is divided
out of the measurement (the aliasing it leaves is below 0.2 % there).

The fit starts from a log-spaced grid of uniform stiffness scales (:data:`GRID`, the
damping ratio kept): the cost of every point is one mapped evaluation, and
Levenberg–Marquardt (:mod:`.levenberg`) runs from the best :data:`STARTS` local minima of
the grid, keeping the lowest. Bins the fit cannot follow at all — a residual above
:data:`OUTLIER_FLOOR` and :data:`OUTLIER_FACTOR` times the median, such as a closed loop's
lowest bins, where the current follows the position through the controller — are left out
and the fit refined once without them. A response that does not determine the unknowns (a log whose
content ends below the first resonance) is reported by its status, not fitted.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable, Mapping, Sequence

import casadi as ca
import numpy as np

from ..errors import ConfigError, IdentificationError
from ..plant.linear import modes, parameter_vector
from ..plant.parameters import Plant, require_chain
from ..plant.symbolic import SymbolicPlant
from ..records import Record
from .anchored import Family, family_values
from .frf import FrequencyResponse, model_response, weighted_median
from .levenberg import MAX_JACOBIAN_CONDITION, Residuals, levenberg_marquardt, residuals_of
from .unknowns import DEFAULT_FREE, estimates_of, families_for, free_elements, parse_free, scaled

__all__ = ["fit_bins", "FrequencyFit", "fit_frequency_response", "response_outputs", "MIN_COHERENCE",
           "TOP_FRACTION", "GRID", "STARTS", "MAX_WEIGHT", "MAX_MAGNITUDE_ERROR"]

#: Bins with a lower coherence are left out.
MIN_COHERENCE = 0.5
#: Bins above this fraction of the sampling rate are left out.
TOP_FRACTION = 0.125
#: The weight γ²/(1 − γ²) at most (a coherence of 0.999).
MAX_WEIGHT = 1000.0
#: A bin whose complex log residual exceeds this, and this many times the median, is
#: left out (module notes).
OUTLIER_FLOOR = 0.1
OUTLIER_FACTOR = 5.0
#: A fit whose median magnitude error exceeds this does not describe the responses (it
#: starts no output-error fit, and ``flexsense frf`` warns).
MAX_MAGNITUDE_ERROR = 0.2
#: Uniform stiffness scales of the global start, and the local minima refined.
GRID = np.geomspace(0.01, 100.0, 41)
STARTS = 3


@dataclasses.dataclass(frozen=True)
class FrequencyFit(Record):
    """The chain fitted to a frequency response.

    Attributes
    ----------
    plant : Plant
        The plant with the fitted chain.
    parameters : dict of str to tuple of float
        Each free family per spring or mass.
    resonances, anti_resonances : tuple of float
        The fitted plant's natural frequencies, free and clamped at the motor [rad/s].
    magnitude_error : float
        Median relative magnitude error of the fitted plant's response over the fitted bins
        (octaves weighted alike; :func:`.frf.weighted_median`).
    condition_number : float
        Of the scaled Jacobian at the optimum.
    n_bins : int
        Bins fitted, over every output (the outliers left out).
    band : tuple of float
        The lowest and the highest fitted bin [rad/s].
    status : {"converged", "stalled", "max_iter", "ill-conditioned"}
        ``ill-conditioned``: the response does not determine the unknowns (condition
        number above :data:`.levenberg.MAX_JACOBIAN_CONDITION`).
    grid_scale : float
        The uniform stiffness scale the best refinement started from.
    cost : float
        The weighted sum of squared log-residuals at the optimum, over the bins kept (twice
        ``n_bins`` residuals: magnitude and phase).
    n_free : int
        The unknowns fitted.
    elapsed : float
        [s].
    """

    plant: Plant
    parameters: dict[str, tuple[float, ...]]
    resonances: tuple[float, ...]
    anti_resonances: tuple[float, ...]
    magnitude_error: float
    condition_number: float
    n_bins: int
    band: tuple[float, float]
    status: str
    grid_scale: float
    cost: float
    n_free: int
    elapsed: float

    @property
    def is_usable(self) -> bool:
        """Converged and well conditioned: fit to start from."""
        return self.status == "converged"


def response_outputs(names: Sequence[str], n: int) -> list[tuple[str, int]]:
    """Each output name as (kind, index): ``position`` (the motor, index 0),
    ``position_j`` (mass j) or ``shaft_torque_j`` (spring j).

    Parameters
    ----------
    names : sequence of str
    n : int
        The chain's masses.

    Returns
    -------
    list of (str, int)

    Raises
    ------
    ConfigError
        A name that is none of these, or an index outside 1..n.
    """
    out = []
    for name in names:
        kind, _, index = name.rpartition("_")
        if name == "position":
            out.append(("position", 0))
        elif kind in ("position", "shaft_torque") and index.isdigit() and 1 <= int(index) <= n:
            out.append((kind, int(index)))
        else:
            raise ConfigError(f"frequency response: expected an output position, "
                              f"position_j or shaft_torque_j with j in 1..{n}, found "
                              f"{name!r}")
    return out


def _response_function(plant: Plant, families: Sequence[Family],
                       outputs: Sequence[tuple[str, int]]) -> ca.Function:
    """CasADi ``(q, ω) -> (y, ∂y/∂q)``: the real parts of the outputs' responses, then their
    imaginary parts, at one frequency."""
    chain = require_chain(plant, "the frequency-response fit")
    n, size = chain.n, chain.n + 1
    q = ca.SX.sym("q", sum(f.size for f in families))
    v = family_values(families, q)
    p = ca.SX(ca.DM(parameter_vector(plant)))
    p[3:3 + n] = v["inertias"]
    p[3 + n:3 + 2 * n] = v["stiffness"]
    p[3 + 2 * n:3 + 3 * n] = v["damping"]
    p[3 + 3 * n:3 + 4 * n] = v["ground_damping"]
    m, d, k = SymbolicPlant(n, chain.gear_ratios).matrices(p)
    w = ca.SX.sym("w")
    real, imag = k - w**2 * m, w * d
    rhs = ca.DM.zeros(2 * size, 1)
    rhs[0] = plant.actuator.torque_constant
    x = ca.solve(ca.blockcat([[real, -imag], [imag, real]]), rhs)
    re_parts, im_parts = [], []
    for kind, j in outputs:
        if kind == "position":
            re_parts.append(x[j])
            im_parts.append(x[size + j])
            continue
        g = 1.0 / chain.gear_ratios[j - 1]  # twist θ_{j−1}/r_j − θ_j times k_j + jω c_j
        tr, ti = g * x[j - 1] - x[j], g * x[size + j - 1] - x[size + j]
        kj, cj = v["stiffness"][j - 1], w * v["damping"][j - 1]
        re_parts.append(kj * tr - cj * ti)
        im_parts.append(kj * ti + cj * tr)
    y = ca.vertcat(*re_parts, *im_parts)
    return ca.Function("response", [q, w], [y, ca.jacobian(y, q)])


def fit_bins(frf: FrequencyResponse, dt: float, held: bool = True
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bins a response fit uses (module notes): excited, coherence above
    :data:`MIN_COHERENCE`, below :data:`TOP_FRACTION` of the sampling rate; the hold
    divided out of a held input's response.

    Parameters
    ----------
    frf : FrequencyResponse
    dt : float
        The log's sample interval [s].
    held : bool, optional
        The input held over each sample (default).

    Returns
    -------
    frequency : ndarray
        [rad/s].
    response : ndarray of complex
    coherence : ndarray
        Capped where its weight ``γ²/(1 − γ²)`` would pass :data:`MAX_WEIGHT`.
    """
    good = frf.excited & (frf.coherence > MIN_COHERENCE) & (
        frf.frequency <= 2 * math.pi * TOP_FRACTION / dt)
    w = frf.frequency[good]
    h = frf.response[good]
    if held:  # divide out the hold: e^{−jωT/2} sinc(ωT/2)
        h = h / (np.exp(-0.5j * w * dt) * np.sinc(w * dt / (2 * math.pi)))
    return w, h, np.minimum(frf.coherence[good], MAX_WEIGHT / (1 + MAX_WEIGHT))


def fit_frequency_response(plant: Plant, responses: Mapping[str, FrequencyResponse],
                           dt: float, *, held: bool = True,
                           free: Sequence[str] = DEFAULT_FREE,
                           per_spring: bool = False) -> FrequencyFit:
    """The chain's free parameters from measured frequency responses (module notes).

    Parameters
    ----------
    plant : Plant
        The identified actuator (taken as known) and a chain: its known parameters, and the
        relative profile of the free ones (their scale need not be near).
    responses : mapping of str to FrequencyResponse
        By output (:func:`response_outputs`): from the motor's input to ``position`` (the
        motor), ``position_j`` or ``shaft_torque_j``.
    dt : float
        The log's sample interval [s].
    held : bool, optional
        The input held over each sample (zero-order hold; default).
    free : sequence of str, optional
        As :func:`.model.identify_chain_model`'s (default stiffness and damping).
    per_spring : bool, optional
        One value per spring (or mass) of each free family.

    Returns
    -------
    FrequencyFit

    Raises
    ------
    IdentificationError
        No output, or fewer fitted bins than three per unknown.
    ConfigError
        An unknown output.
    """
    t0 = _time.perf_counter()
    chain = require_chain(plant, "the frequency-response fit")
    outputs = response_outputs(list(responses), chain.n)
    if not outputs:
        raise IdentificationError("frequency response: no output to fit")
    families = families_for(plant, chain, free_elements(parse_free(free), chain.n, 0,
                                                        per_spring))
    nq = sum(f.size for f in families)
    freq, h_meas, sqrt_w, counts = _measured_bins(responses, dt, held, nq)
    evaluate = _log_residuals(_response_function(plant, families, outputs), freq, counts,
                              h_meas, sqrt_w, nq)

    def summary(z: np.ndarray) -> Residuals:
        return residuals_of(*evaluate(z))

    def cost(z: np.ndarray) -> float:
        r = evaluate(z)[0]
        return float(np.sum(r * r))

    all_w = np.concatenate(freq)
    dof = max(2 * all_w.size - nq, 1)
    z, status, scale = _best_start(summary, cost, families, nq, dof)
    # bins the model cannot follow at all (a closed loop's bias where its controller
    # dominates, a spur) are left out and the fit refined once without them
    raw = evaluate(z)[0] / np.where(sqrt_w > 0, sqrt_w, 1.0)
    miss = np.hypot(raw[0], raw[1])
    outliers = miss > max(OUTLIER_FLOOR, OUTLIER_FACTOR * float(np.median(miss)))
    if outliers.any() and (~outliers).sum() >= 3 * nq:
        sqrt_w[outliers] = 0.0  # the residuals' weights: evaluate sees them
        z, status, _ = levenberg_marquardt(summary, z, np.ones(2), nq, dof, None, 0)
    kept = ~outliers if (~outliers).sum() >= 3 * nq else np.ones(outliers.size, bool)
    cond = _condition(evaluate(z)[1].reshape(-1, nq))
    if cond > MAX_JACOBIAN_CONDITION:
        status = "ill-conditioned"
    estimates, _ = estimates_of(families, z, np.zeros(nq), chain, 0)
    fitted = dataclasses.replace(plant, chain=dataclasses.replace(chain, **estimates))
    model = np.concatenate([
        model_response(fitted, w, dt=dt if held else None, output=name)
        for name, w in zip(responses, freq)])
    top = 2 * math.pi * TOP_FRACTION / dt
    raw_meas = np.concatenate([frf.response[frf.excited & (frf.coherence > MIN_COHERENCE)
                                            & (frf.frequency <= top)]
                               for frf in responses.values()])
    error = weighted_median(np.abs(np.abs(raw_meas) / np.maximum(np.abs(model), 1e-300) - 1)[kept],
                            (sqrt_w**2)[kept])
    return FrequencyFit(
        plant=fitted, parameters=estimates,
        resonances=tuple(map(float, modes(fitted).omega)),
        anti_resonances=tuple(map(float, modes(fitted, boundary="clamped").omega)),
        magnitude_error=error, condition_number=cond, n_bins=int(kept.sum()),
        band=(float(all_w[kept].min()), float(all_w[kept].max())), status=status, grid_scale=scale,
        cost=cost(z), n_free=nq, elapsed=_time.perf_counter() - t0)


def _measured_bins(responses: Mapping[str, FrequencyResponse], dt: float, held: bool, nq: int
                   ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, list[int]]:
    """Each output's fitted bins (:func:`fit_bins`): their frequencies, the responses and
    weights ``sqrt(γ²/(1 − γ²))`` of all of them, and each output's count; refused where
    there are fewer than three per unknown or an output has none."""
    measured, freq, weight = [], [], []
    for frf in responses.values():
        w, h, coh = fit_bins(frf, dt, held)
        measured.append(h)
        freq.append(w)
        weight.append(np.sqrt(coh / (1 - coh)))
    counts = [h.size for h in measured]
    if sum(counts) < 3 * nq or min(counts) == 0:
        raise IdentificationError(
            f"frequency response: {sum(counts)} bins are excited and coherent (coherence > "
            f"{MIN_COHERENCE}, below {TOP_FRACTION:g} fs), expected at least {3 * nq} and "
            f"some for every output; excite the resonances (a broadband log)")
    return freq, np.concatenate(measured), np.concatenate(weight), counts


def _log_residuals(f_one: ca.Function, freq: list[np.ndarray], counts: list[int],
                   h_meas: np.ndarray, sqrt_w: np.ndarray, nq: int
                   ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``evaluate(z)``: the weighted residuals of log |H| and of the phase at every bin,
    shape (2, M), and their Jacobian (2, M, nq) — every output at every bin in one mapped
    evaluation, each bin keeping its own output's. ``sqrt_w`` is read at each call (its
    outliers zeroed by the caller)."""
    all_w = np.concatenate(freq)
    mapped = f_one.map(all_w.size)
    n_out = len(counts)
    pick = (np.repeat(np.arange(n_out), counts), np.arange(all_w.size))
    log_meas = np.log(np.maximum(np.abs(h_meas), 1e-300))

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = mapped(ca.repmat(ca.DM(z), 1, all_w.size), ca.DM(all_w).T)
        y, jac = np.asarray(out[0]), np.asarray(out[1]).reshape(2 * n_out, all_w.size, nq)
        h = y[:n_out][pick] + 1j * y[n_out:][pick]
        dh = jac[:n_out][pick] + 1j * jac[n_out:][pick]
        with np.errstate(divide="ignore", invalid="ignore"):
            dlog = dh / h[:, None]
            res = np.log(np.abs(h)) - log_meas, np.angle(h * np.conj(h_meas))
        raw = np.array(res) * sqrt_w
        jj = np.array([dlog.real, dlog.imag]) * sqrt_w[None, :, None]
        bad = not (np.isfinite(raw).all() and np.isfinite(jj).all())
        return (np.full_like(raw, 1e150) if bad else raw), np.nan_to_num(jj)

    return evaluate


def _best_start(summary: Callable[[np.ndarray], Residuals], cost: Callable[[np.ndarray], float],
                families: list[Family], nq: int, dof: int) -> tuple[np.ndarray, str, float]:
    """The fit from the :data:`STARTS` best local minima of the cost over the uniform
    scales of :data:`GRID`, the least one kept: its unknowns, status and starting scale."""
    grid = [cost(scaled(families, s)) for s in GRID]
    minima = [i for i in range(len(grid)) if (i == 0 or grid[i] <= grid[i - 1])
              and (i == len(grid) - 1 or grid[i] <= grid[i + 1])]
    best: tuple[float, np.ndarray, str, float] | None = None
    for i in sorted(minima, key=lambda i: grid[i])[:STARTS]:
        z, status, _ = levenberg_marquardt(summary, scaled(families, float(GRID[i])),
                                           np.ones(2), nq, dof, None, 0)
        c = cost(z)
        if best is None or c < best[0]:
            best = (c, z, status, float(GRID[i]))
    if best is None:  # unreachable: the grid has at least one minimum
        raise IdentificationError("frequency response: no start to refine")
    return best[1], best[2], best[3]


def _condition(jac: np.ndarray) -> float:
    """The condition number of a Jacobian with its columns scaled to unit norm (inf where
    a column is zero)."""
    norms = np.sqrt(np.sum(jac**2, axis=0))
    sv = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return float(sv[0] / sv[-1]) if sv[-1] > 0 and np.all(norms > 0) else math.inf
