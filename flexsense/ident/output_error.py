"""Levenberg–Marquardt on the output-error fit's samples (:mod:`.model`).

:func:`fit_output_error` runs the fit of :mod:`.model` on a :class:`.fit_data.FitData`
store, read a chunk at a time by every pass: the initial-state directions the log shows,
the refusal of what it does not determine (at the start and at the optimum), the grid of
uniform stiffness scales that replaces a poor start (read on the first :data:`SEARCH_ROWS`
samples of a longer log: it only finds the basin), the reflected torque alone then every
output weighted by its own residual RMS until the weights settle, the sandwich
covariance of block scores, and a probe for other minima (:func:`probe_starts`: the fit
again from the optimum with the stiffness moved to each other local minimum of the
start's stiffness grid; an end that fits alike or better and lies apart is reported,
never picked silently). The module notes of
:mod:`.model` say why each step is there.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import IdentificationError
from ..plant.parameters import Chain
from ..records import Finding, Record
from .anchored import Family, fastest_mode
from .fit_data import FitData
from .levenberg import (
    ResidualChunks,
    Residuals,
    chain_remedy,
    levenberg_marquardt,
    refuse_unidentifiable,
    scaled_inverse,
)
from .lsq import MIN_BLOCKS, block_length, covariance_note, sandwich
from .modal_runner import ChainRunner
from .results import SERIES_POINTS
from .unknowns import scaled

__all__ = ["OutputErrorFit", "OutputErrorProblem", "fit_output_error", "probe_starts", "MAX_RELATIVE_ERROR",
           "GRID_POINTS", "GRID_GAIN", "RK4_STABLE", "INITIAL_STATE_CONDITION", "PROBE_ALIKE",
           "PROBE_APART", "PROBE_APART_SCALE"]

#: Passes of output re-weighting at most (several outputs only).
_MAX_PASSES = 4
#: The weights have settled when none moves by more than this fraction.
_WEIGHT_TOL = 0.05
#: A fit whose standard error of a parameter exceeds this fraction of its value does not
#: determine it.
MAX_RELATIVE_ERROR = 1.0
#: The global start: grid points of the uniform stiffness scale over 0.1–10×, and how much
#: smaller its best residual must be than the start's to replace it. Runge–Kutta 4 is
#: stable to ω h ≈ 2.8; the grid stays below this.
GRID_POINTS = 21
GRID_GAIN = 2.0
RK4_STABLE = 2.5
#: The samples the stiffness grid reads on a longer log: it only finds the basin.
SEARCH_ROWS = 1 << 15


def _grid_start(cost: Callable[[np.ndarray], float], families: list[Family], chain: Chain,
                dt: float, substeps: int) -> tuple[float, float, tuple[float, ...]]:
    """The best uniform stiffness scale of a log-spaced grid (1 when none beats the start
    by :data:`GRID_GAIN`), its residual's ratio to the start's, and the scales of the
    grid's local minima (the starts of :func:`probe_starts`); ``cost(q)`` is the weighted
    residual sum of squares at log-scales q. Scales at which the integrator would go
    unstable are skipped."""
    omega_h = fastest_mode(chain) * dt / substeps  # ω_max h at scale 1 (ω grows as √scale)
    top = min(10.0, (RK4_STABLE / max(omega_h, 1e-12)) ** 2)
    base = cost(scaled(families, 1.0))
    grid = [g for g in np.geomspace(0.1, 10.0, GRID_POINTS) if g <= top]
    costs = [cost(scaled(families, g)) for g in grid]
    best = int(np.argmin(costs))
    padded = [math.inf, *costs, math.inf]
    minima = tuple(float(grid[i]) for i in range(len(grid))
                   if padded[i + 1] < padded[i] and padded[i + 1] < padded[i + 2])
    if costs[best] * GRID_GAIN < base:
        return float(grid[best]), base / costs[best], minima
    return 1.0, 1.0, minima


#: The initial state's directions kept: those whose singular value in the start's scaled
#: Jacobian is within this factor of the largest (only when some are not, so that every
#: log whose initial state is determined is fitted exactly as before).
INITIAL_STATE_CONDITION = 1e6


def _shown_initial_states(jac: np.ndarray) -> np.ndarray | None:
    """The basis (2n, r) of the initial twist directions the log determines, in the
    state's own coordinates, or None when it determines them all (the scaled block's
    condition number within :data:`INITIAL_STATE_CONDITION`)."""
    scale = np.sqrt(np.sum(jac**2, axis=0))
    safe = np.where(scale > 0, scale, 1.0)
    _, sv, vt = np.linalg.svd(jac / safe, full_matrices=False)
    if np.all(scale > 0) and sv[-1] * INITIAL_STATE_CONDITION >= sv[0]:
        return None
    keep = sv * INITIAL_STATE_CONDITION >= sv[0]
    return np.asarray(vt[keep].T / safe[:, None])



@dataclass(frozen=True)
class OutputErrorFit(Record):
    """What :func:`fit_output_error` found: the unknowns, their log-parameters' standard
    errors, and the fit's figures (``series``: time, measured and model of the first output
    at every m-th kept sample).

    Attributes
    ----------
    z : ndarray
        The log-parameters, then the initial state (or its shown directions).
    stderr : ndarray
        The log-parameters' standard errors (relative errors of the parameters).
    status : str
    iterations, passes : int
        Accepted Levenberg–Marquardt steps, weighting passes.
    elapsed : float
        [s].
    kept, masked : int
        Samples in the residual, and those left out (the standstill).
    condition : float
        The scaled Jacobian's condition number at the optimum.
    rms : float
        The first output's residual RMS.
    squares : ndarray
        Each output's residual sum of squares over the kept samples.
    fits : ndarray
        Each output's fit [%].
    series : tuple of ndarray
    others : tuple of (ndarray, float)
        Other minima the probe found (:func:`probe_starts`): their log-parameters and
        their residual's ratio to this one's.
    notes : tuple of Finding
        What the fit did that the result should say (a grid's start, the initial state's
        directions, the covariance).
    """

    z: np.ndarray
    stderr: np.ndarray
    status: str
    iterations: int
    passes: int
    elapsed: float
    kept: int
    masked: int
    condition: float
    rms: float
    squares: np.ndarray
    fits: np.ndarray
    series: tuple[np.ndarray, np.ndarray, np.ndarray]
    others: tuple[tuple[np.ndarray, float], ...] = ()
    notes: tuple[Finding, ...] = ()


@dataclass(frozen=True)
class OutputErrorProblem(Record):
    """What every output-error fit of one log's chain shares, whatever its band or start.

    Attributes
    ----------
    runner : ChainRunner
        The chain's simulation and its Jacobian.
    families : list of Family
        The free families (their log-scales are the first unknowns).
    start : Chain
        The starting chain (the grid's stability bound).
    labels : list of str
        Each unknown's name (the log-scales, then the initial state), for the refusals.
    reflected : bool
        Whether the first output is the reflected torque (fitted alone first).
    dt : float
        The sample interval [s].
    substeps : int
        Runge–Kutta steps per sample.
    remedy : callable
        From a label to what the command can do about a parameter the log does not
        determine (:func:`.unknowns.free_remedy`, :func:`.levenberg.chain_remedy`).
    """

    runner: ChainRunner
    families: list[Family]
    start: Chain
    labels: list[str]
    reflected: bool
    dt: float
    substeps: int
    remedy: Callable[[str], str] = chain_remedy

    @property
    def nq(self) -> int:
        """The log-scales' count."""
        return sum(f.size for f in self.families)


def fit_output_error(data: FitData, problem: OutputErrorProblem, x0: np.ndarray, bw: float,
                     *, grid: bool = False, progress: Callable[[int, float], None] | None = None,
                     scales: np.ndarray | None = None) -> OutputErrorFit:
    """Levenberg–Marquardt on the store's samples, read a chunk at a time (module notes).

    Parameters
    ----------
    data : FitData
    problem : OutputErrorProblem
    x0 : ndarray, shape (2n,)
        The log's first twist.
    bw : float
        The low-pass [rad/s] (the covariance's blocks).
    grid : bool, optional
        Whether the stiffness grid may replace the start.
    progress : callable, optional
        As :func:`.model.identify_chain_model`'s.
    scales : ndarray, shape (nq,), optional
        The log-scales to start from (default zeros: the families' own values).

    Returns
    -------
    OutputErrorFit

    Raises
    ------
    IdentificationError
        The motor stands still, the fit does not converge, or the log does not determine
        an unknown.
    """
    nq, n_out, nx = problem.nq, data.n_outputs, x0.size
    kept, _, std = data.kept_statistics()
    if kept < 10 * (nq + nx):
        raise IdentificationError("the motor stands still for almost the whole log; excite it")
    evaluate = _Evaluator(data, problem.runner, nq, x0, block_length(kept, bw, problem.dt), kept)
    t0 = _time.perf_counter()
    notes: list[Finding] = []
    z = np.concatenate([np.zeros(nq) if scales is None else scales, x0])
    spread = 1.0 / np.maximum(std, 1e-300)
    # the reflected torque alone first (its cost surface is the smoothest), then every
    # output, each weighted by its own residual RMS until the weights settle
    weights = spread.copy()
    if problem.reflected and n_out > 1:
        weights[1:] = 0.0
    # initial directions the log does not show (a long chain's far, fast-decaying modes)
    # are nuisance parameters: left at the log's first twist, the rest estimated
    labels = problem.labels
    shown = _shown_initial_states(evaluate(z).weighted_factor(spread)[:, nq:])
    if shown is not None:
        evaluate.reduce(shown)
        z = np.concatenate([z[:nq], np.zeros(shown.shape[1])])
        labels = labels[:nq] + [f"the initial state's direction {i + 1}"
                                for i in range(shown.shape[1])]
        notes.append(Finding(
            "initial_state",
            f"the log determines {shown.shape[1]} of the {nx} directions of the "
            f"initial twist state; the others (modes it does not show) are left at "
            f"its first samples"))
    dof = max(n_out * kept - z.size, 1)
    refuse_unidentifiable(evaluate(z).weighted_factor(spread), labels, "at the start",
                          problem.remedy)
    minima: tuple[float, ...] = ()
    if grid:  # the safety net against a poor start: a global grid
        z, minima, moved = _grid_scaled(_search_evaluator(evaluate, data, problem, bw, shown),
                                        z, weights, problem)
        notes += moved
    z, status, total_iters, passes, weights = _weighted_passes(
        evaluate, z, weights, nq, dof, progress, kept)
    if status != "converged":
        _refuse_flat(evaluate(z).normal_equations(weights), dof, labels, nq, problem.remedy)
        raise IdentificationError(
            f"the output-error fit did not converge ({status} after {total_iters} "
            f"iterations); start from better values in the plant file or excite more")
    series, measured, residual = _series(data, problem.runner, nq, z[:nq],
                                         evaluate.state_of(z[nq:]))
    cond, sq, note = _covariance(evaluate, z, weights, dof, labels, problem, bw)
    notes.append(Finding("covariance", note))
    others = probe_starts(lambda zz: float(weights**2 @ evaluate(zz).squares),
                          lambda zz: levenberg_marquardt(evaluate, zz, weights, nq, dof, None, 0),
                          z, sq, problem.families, minima)
    return OutputErrorFit(z=z, stderr=sq, status=status, iterations=total_iters, passes=passes,
                          elapsed=_time.perf_counter() - t0, kept=kept,
                          masked=data.n_samples - kept, condition=cond,
                          rms=math.sqrt(residual[0] / kept), squares=residual,
                          fits=100.0 * (1.0 - np.sqrt(residual / measured)), series=series,
                          others=others, notes=tuple(notes))


def _search_evaluator(evaluate: _Evaluator, data: FitData, problem: OutputErrorProblem,
                      bw: float, shown: np.ndarray | None) -> _Evaluator:
    """The evaluator the stiffness grid searches with: ``evaluate`` itself, or on a log of
    more than :data:`SEARCH_ROWS` samples one over its first rows (the grid only finds the
    basin the fit then descends on every row)."""
    if data.n_samples <= SEARCH_ROWS:
        return evaluate
    head = data.head(SEARCH_ROWS)
    kept = head.kept_statistics()[0]
    search = _Evaluator(head, problem.runner, problem.nq, evaluate.x0,
                        block_length(kept, bw, problem.dt), kept)
    if shown is not None:
        search.reduce(shown)
    return search


class _Evaluator:
    """``evaluate(z)``: the residuals at z = [q; x0] (or [q; β], x0 = ``state_of(β)`` once
    :meth:`reduce` has left the directions the log does not show at the log's first
    twist), gathered over the store in chunks (no whole Jacobian is held), with each
    output's scores per block of ``block`` kept samples (the residuals of filtered signals
    are coloured). The last point is kept: a pass ends where the next starts, and the
    result is read where the last pass ended (each costs a whole Jacobian)."""

    def __init__(self, data: FitData, runner: ChainRunner, nq: int, x0: np.ndarray,
                 block: int, kept: int) -> None:
        self.data, self.runner, self.nq, self.x0 = data, runner, nq, x0
        self.block, self.n_blocks = block, -(-kept // block)
        self.shown: np.ndarray | None = None
        self.last: tuple[np.ndarray, Residuals, np.ndarray] | None = None

    def reduce(self, shown: np.ndarray) -> None:
        """Estimate the initial state along ``shown``'s columns only."""
        self.shown, self.last = shown, None

    def state_of(self, rest: np.ndarray) -> np.ndarray:
        """The initial state of the unknowns after the log-scales."""
        return self.x0 + self.shown @ rest if self.shown is not None else rest

    @property
    def scores(self) -> np.ndarray:
        """The last point's block scores, shape (n_out, n_blocks, nz)."""
        if self.last is None:  # unreachable: the fit evaluates before it reads scores
            raise IdentificationError("the output-error fit: no point evaluated yet")
        return self.last[2]

    def __call__(self, z: np.ndarray) -> Residuals:
        if self.last is not None and np.array_equal(self.last[0], z):
            return self.last[1]
        nq, n_out = self.nq, self.data.n_outputs
        sums = ResidualChunks(n_out, z.size)
        scores = np.zeros((n_out, self.n_blocks, z.size))
        done = 0  # kept samples before the chunk
        for a, y, jac in self.runner.chunks(z[:nq], self.state_of(z[nq:]), self.data.inputs()):
            target, keep = self.data.outputs(a, a + y.shape[1])
            res = (y - target)[:, keep]
            part = jac[:, keep]
            if self.shown is not None:
                part = np.concatenate([part[..., :nq], part[..., nq:] @ self.shown], axis=-1)
            sums.add(res, part)
            ids = (done + np.arange(res.shape[1])) // self.block
            done += res.shape[1]
            if ids.size:  # ids rise: each block's run of the chunk summed at once
                firsts = np.concatenate([[0], np.flatnonzero(np.diff(ids)) + 1])
                scores[:, ids[firsts]] += np.add.reduceat(res[:, :, None] * part, firsts,
                                                          axis=1)
        out = sums.result()
        self.last = (z.copy(), out, scores)
        return out


def _grid_scaled(evaluate: _Evaluator, z: np.ndarray, weights: np.ndarray,
                 problem: OutputErrorProblem
                 ) -> tuple[np.ndarray, tuple[float, ...], tuple[Finding, ...]]:
    """The start moved to the best uniform stiffness scale of the grid where it is
    :data:`GRID_GAIN` better, the grid's other minima, and the note of the move."""
    nq = problem.nq

    def projected(q: np.ndarray) -> float:
        """The weighted residual at log-scales q with the initial state at its best for
        them (the outputs are linear in it): a chain's transient from a guessed initial
        state decays faster the stiffer and more damped it is, which would pull a grid
        that kept the guess toward the stiffest scale."""
        normal, grad, value = evaluate(np.concatenate([q, z[nq:]])).normal_equations(weights)
        if z.size > nq:
            gx = grad[nq:]
            value -= float(gx @ np.linalg.lstsq(normal[nq:, nq:], gx, rcond=None)[0])
        return max(value, 0.0) if math.isfinite(value) else math.inf

    scale, gain, minima = _grid_start(projected, problem.families, problem.start, problem.dt,
                                      problem.substeps)
    if scale == 1.0:
        return z, minima, ()
    z = z.copy()
    z[:nq] = scaled(problem.families, scale)
    return z, minima, (Finding(
        "start", f"started from the stiffness × {scale:.3g} (a log-spaced grid of "
        f"{GRID_POINTS} uniform scales, 0.1–10×, found its residual {gain:.3g}× smaller "
        f"than at the plant's values)"),)


def _weighted_passes(evaluate: _Evaluator, z: np.ndarray, weights: np.ndarray, nq: int,
                     dof: int, progress: Callable[[int, float], None] | None, kept: int
                     ) -> tuple[np.ndarray, str, int, int, np.ndarray]:
    """Levenberg–Marquardt passes, each output reweighted by its residual RMS after each,
    until the weights settle (one pass for one output): the unknowns, the status, the
    iterations and passes, and the weights."""
    n_out = weights.size
    total_iters = passes = 0
    status = "converged"
    while passes < (_MAX_PASSES if n_out > 1 else 1):
        passes += 1
        z, status, iters = levenberg_marquardt(evaluate, z, weights, nq, dof, progress,
                                               total_iters)
        total_iters += iters
        if status != "converged" or n_out == 1:
            break
        new = 1.0 / np.maximum(np.sqrt(evaluate(z).squares / kept), 1e-300)
        settled = bool(np.all(weights > 0) and np.all(np.abs(new / weights - 1) <= _WEIGHT_TOL))
        weights = new
        if settled:
            break
    return z, status, total_iters, passes, weights


def _covariance(evaluate: _Evaluator, z: np.ndarray, weights: np.ndarray, dof: int,
                labels: list[str], problem: OutputErrorProblem, bw: float
                ) -> tuple[float, np.ndarray, str]:
    """The condition number at the optimum, the log-scales' standard errors and the note
    that says how they were taken: the sandwich of block scores (the white-residual
    covariance is optimistic for coloured residuals), white when the log is too short for
    blocks; refused where the log does not determine an unknown."""
    remedy = problem.remedy
    final = evaluate(z)
    scores = np.einsum("o,obz->bz", weights**2, evaluate.scores)
    factor = final.weighted_factor(weights)
    cond = refuse_unidentifiable(factor, labels, "at the optimum", remedy)
    inverse = scaled_inverse(factor.T @ factor)
    blocks = evaluate.n_blocks >= MIN_BLOCKS
    cov_z = sandwich(inverse, scores) if blocks else \
        float(weights**2 @ final.squares) / dof * inverse
    note = covariance_note("blocks" if blocks else "white", evaluate.block,
                           periods=evaluate.block * bw * problem.dt / (2 * math.pi))
    sq = np.sqrt(np.maximum(np.diag(cov_z)[:evaluate.nq], 0.0))
    _refuse_undetermined(sq, labels, remedy)
    return cond, sq, note


#: Another minimum is reported when its residual is within this fraction of the optimum's
#: (or smaller) and it lies apart: beyond 2 standard errors and :data:`PROBE_APART` (a
#: log-scale) in some parameter. A grid minimum within :data:`PROBE_APART_SCALE` of the
#: optimum's uniform stiffness scale is its own basin and not probed.
PROBE_ALIKE, PROBE_APART, PROBE_APART_SCALE = 0.01, 0.01, 1.5


def probe_starts(cost: Callable[[np.ndarray], float],
                 fit: Callable[[np.ndarray], tuple[np.ndarray, str, int]],
                 z: np.ndarray, stderr: np.ndarray, families: list[Family],
                 minima: Sequence[float]) -> tuple[tuple[np.ndarray, float], ...]:
    """Other minima of the fit: Levenberg–Marquardt again from the optimum with its
    stiffness moved to each local minimum of the start's stiffness grid that lies away from
    it, each end kept when it fits alike or better and lies apart (module notes). A grid
    with one minimum costs nothing.

    Parameters
    ----------
    cost : callable
        The weighted residual sum of squares at a point.
    fit : callable
        Levenberg–Marquardt from a point: (z, status, iterations).
    z : ndarray
        The optimum.
    stderr : ndarray
        Its log-parameters' standard errors.
    families : list of Family
    minima : sequence of float
        The uniform stiffness scales (relative to the start) of the grid's local minima.

    Returns
    -------
    tuple of (ndarray, float)
        Each other minimum and its residual's ratio to the optimum's.
    """
    nq = stderr.size
    unit = scaled(families, math.e)  # the log-scales of a uniform stiffness × e
    moved = unit != 0
    here = math.exp(float(np.mean(z[:nq][moved] / unit[moved]))) if moved.any() else 1.0
    starts = [g / here for g in minima
              if max(g / here, here / g) > PROBE_APART_SCALE]
    if not starts:
        return ()
    best = cost(z)
    found: list[tuple[np.ndarray, float]] = []
    for factor in starts:
        start = z.copy()
        start[:nq] += scaled(families, factor)
        end, status, _ = fit(start)
        if status != "converged":
            continue
        ratio = cost(end) / best if best > 0 else 1.0
        gap = np.abs(end[:nq] - z[:nq])
        apart = bool(np.any((gap > 2 * stderr) & (gap > PROBE_APART)))
        if apart and ratio < 1 + PROBE_ALIKE and not any(
                np.allclose(end[:nq], other[:nq], atol=PROBE_APART) for other, _ in found):
            found.append((end, ratio))
    return tuple(found)


def _refuse_flat(normal: tuple[np.ndarray, np.ndarray, float], dof: int, labels: list[str],
                 nq: int, remedy: Callable[[str], str]) -> None:
    """A fit that could not move because the log does not determine a parameter (its
    white-residual standard error where it stopped) is refused as such, not as one that
    did not converge."""
    h, _, cost = normal
    sq = np.sqrt(np.maximum(np.diag(scaled_inverse(h)) * cost / dof, 0.0))[:nq]
    _refuse_undetermined(sq, labels, remedy, " where the fit stopped")


def _refuse_undetermined(sq: np.ndarray, labels: list[str], remedy: Callable[[str], str],
                         where: str = "") -> None:
    """Refuse a log-parameter whose standard error (its relative error) exceeds
    :data:`MAX_RELATIVE_ERROR`, naming it and what the command can do about it."""
    if not (sq.size and sq.max() > MAX_RELATIVE_ERROR):
        return
    worst = int(np.argmax(sq))
    pct = 100 * float(sq[worst])
    shown = f"{pct:.0f}" if pct < 1e6 else f"{pct:.3g}"
    raise IdentificationError(
        f"the log does not determine {labels[worst]} (its standard error is {shown} % of "
        f"its value{where}): {remedy(labels[worst])}, excite more or add a sensor near it")


def _series(data: FitData, runner: ChainRunner, nq: int, q: np.ndarray, x0: np.ndarray
            ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray, np.ndarray]:
    """The fit at the optimum: the first output's series (time, measured, model at every
    m-th kept sample, :data:`.results.SERIES_POINTS` at most) and each output's sums of
    squares of the measured and of the residual over the kept samples."""
    step = max(1, math.ceil(data.n_samples / SERIES_POINTS))
    measured, residual = np.zeros(data.n_outputs), np.zeros(data.n_outputs)
    parts: list[list[np.ndarray]] = [[], [], []]
    a = 0
    for y in runner.output_chunks(q, x0, data.inputs()):
        target, keep = data.outputs(a, a + y.shape[1])
        shown = keep & (np.arange(a, a + y.shape[1]) % step == 0)
        measured += np.sum(target[:, keep] ** 2, axis=1)
        residual += np.sum((y - target)[:, keep] ** 2, axis=1)
        parts[0].append(data.times(a, a + y.shape[1])[shown])
        parts[1].append(np.array(target[0, shown]))
        parts[2].append(y[0, shown])
        a += y.shape[1]
    whole = tuple(np.concatenate(p) for p in parts)
    return (whole[0], whole[1], whole[2]), measured, residual
