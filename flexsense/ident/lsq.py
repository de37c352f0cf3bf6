"""Constrained linear least squares on compressed data (cvxpy + Clarabel).

Never one row per sample to cvxpy: :func:`compress` makes one pass over the regressor
rows, in chunks that stay in cache, and accumulates the Gram matrix ``[A b]ᵀ[A b]`` (memory
independent of the log length; about the cost of forming ``AᵀA`` once). The small problem
is then equilibrated (columns scaled to unit norm, which the Gram entries allow exactly),
factored ``Gs = RᵀR`` (Cholesky), and posed as ``min ‖R₁₁ z − r₁₂‖²`` subject to the physical
bounds on ``x = D z``. The cvxpy problem is built once per (size, bounds) with Parameters
and is DPP, so batch jobs only re-solve it.

The normal equations square the condition number of the *equilibrated* regressor; the
condition number is reported, and above :data:`MAX_REGRESSOR_CONDITION` the problem is refused
(``IdentificationError``) rather than solved into noise.

Standard errors that survive coloured residuals: with ``block`` rows, :func:`compress` also
keeps each block's ``[AᵀA | Aᵀb]``, so that once x is known each block's score
``s_b = A_bᵀ (A_b x − b_b)`` is exact, and the covariance is the sandwich
``G⁻¹ (Σ s_b s_bᵀ) G⁻¹`` (batch means: blocks much longer than the residual's correlation
are nearly independent, whatever its colour). The residuals of zero-phase-filtered
regressors are strongly correlated, and the white-residual ``σ² G⁻¹`` put F_c's standard
error ~20× below its actual error (:func:`block_length` chooses the blocks).
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cvxpy as cp
import numpy as np

from ..errors import DataError, IdentificationError
from ..records import Record

__all__ = ["Compressed", "compress", "compress_instrumented", "LeastSquaresSolution",
           "solve_bounded", "with_residuals_of", "condition_number", "MAX_REGRESSOR_CONDITION",
           "block_length", "sandwich", "jackknife", "merged", "covariance_note", "MIN_BLOCKS"]

#: An equilibrated regressor matrix worse conditioned than this does not determine its
#: parameters: the least squares is refused.
MAX_REGRESSOR_CONDITION = 1e7
#: Blocks of the sandwich covariance: at least BLOCK_PERIODS periods of the regressors'
#: low-pass each and at most MAX_BLOCKS blocks; a log too short for MIN_BLOCKS such blocks
#: gets MIN_BLOCKS shorter ones (fewer would not estimate the scores' spread; shorter ones
#: are somewhat optimistic, and one sample each — the white-residual covariance — far
#: more).
BLOCK_PERIODS = 10
MAX_BLOCKS = 2000
MIN_BLOCKS = 12
#: Neighbouring block scores more correlated than this are merged (:func:`merged`).
SCORE_CORRELATION = 0.2


def block_length(n_rows: int, bandwidth: float, dt: float) -> int:
    """Rows per block of the sandwich covariance (module notes).

    Parameters
    ----------
    n_rows : int
        Rows of the whole problem.
    bandwidth : float
        The regressors' low-pass [rad/s] (their correlation time is about its period).
    dt : float
        Sample interval [s].

    Returns
    -------
    int
    """
    periods = math.ceil(BLOCK_PERIODS * 2 * math.pi / (bandwidth * dt))
    return max(min(periods, n_rows // MIN_BLOCKS), math.ceil(n_rows / MAX_BLOCKS), 2)


def covariance_note(kind: str, block: int, *, periods: float = math.inf) -> str:
    """What a result's standard errors assume, for its notes.

    Parameters
    ----------
    kind : {"blocks", "jackknife", "white"}
    block : int
        Rows per block.
    periods : float, optional
        The block's length in periods of the band (below :data:`BLOCK_PERIODS`: a short
        log's blocks, said to be somewhat optimistic).

    Returns
    -------
    str
    """
    if kind == "blocks" and periods < BLOCK_PERIODS:
        return (f"standard errors from the scores of {block}-sample blocks, "
                f"{periods:.2g} periods of the band (the log is too short for {MIN_BLOCKS} "
                f"blocks of {BLOCK_PERIODS}): treat them as somewhat optimistic")
    if kind == "blocks":
        return (f"standard errors from the scores of {block}-sample blocks (a sandwich: valid "
                f"for coloured residuals)")
    if kind == "jackknife":
        return (f"standard errors from a delete-one-block jackknife over {block}-sample "
                f"blocks (valid for coloured residuals and blocks of unequal information)")
    return (f"standard errors assume white residuals (the log is too short for {MIN_BLOCKS} "
            f"blocks of {block} samples): treat them as optimistic")


def merged(scores: np.ndarray, *also: np.ndarray) -> tuple[np.ndarray, ...]:
    """Block scores merged pairwise while neighbours stay correlated (lag-1 correlation
    above :data:`SCORE_CORRELATION`, averaged over the parameters) and at least
    2 × :data:`MIN_BLOCKS` blocks remain: blocks shorter than the residual's correlation
    are not independent, and their sandwich would be optimistic (on a log without
    excitation, a stiffness well off its truth inside a narrow interval before merging).

    Parameters
    ----------
    scores : ndarray, shape (B, p)
    *also : ndarray, shape (B, ...)
        Other per-block sums (e.g. each block's normal matrix), merged in the same pairs.

    Returns
    -------
    tuple of ndarray
        The merged scores, shape (B', p) with B' <= B, then each of ``also`` merged alike.
    """
    arrays = (scores, *also)
    while scores.shape[0] >= 2 * MIN_BLOCKS:
        centred = scores - scores.mean(axis=0)
        norm = np.sum(centred**2, axis=0)
        rho = np.sum(centred[1:] * centred[:-1], axis=0) / np.where(norm > 0, norm, 1.0)
        if float(np.mean(rho)) <= SCORE_CORRELATION:
            break
        even = scores.shape[0] // 2 * 2
        arrays = tuple(np.concatenate([a[:even:2] + a[1:even:2], a[even:]]) for a in arrays)
        scores = arrays[0]
    return arrays


def sandwich(inverse: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """``G⁻¹ (Σ s_b s_bᵀ) G⁻¹ · B/(B − p)`` from the block scores (B, p).

    Parameters
    ----------
    inverse : ndarray, shape (p, p)
        ``G⁻¹``, the inverse of the normal matrix.
    scores : ndarray, shape (B, p)
        Each block's ``A_bᵀ r_b``.

    Returns
    -------
    ndarray, shape (p, p)
    """
    (scores,) = merged(scores)
    n_blocks, p = scores.shape
    meat = scores.T @ scores * (n_blocks / max(n_blocks - p, 1))
    cov = inverse @ meat @ inverse
    return np.asarray(0.5 * (cov + cov.T))


def jackknife(grams: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """Delete-one-block jackknife covariance, linearised at the optimum: leaving block b
    out moves the estimate by ``(G − G_b)⁻¹ s_b`` (one Gauss–Newton step, the gradient of
    the other blocks being ``−s_b``), and the covariance is ``(B − 1)/B`` times the spread
    of those moves. Unlike the sandwich it sees each block's leverage: with few blocks of
    unequal information (a log whose excitation is in a few transients) the sandwich is
    optimistic and the jackknife is not.

    Parameters
    ----------
    grams : ndarray, shape (B, p, p)
        Each block's ``J_bᵀ J_b``.
    scores : ndarray, shape (B, p)
        Each block's ``J_bᵀ r_b``.

    Returns
    -------
    ndarray, shape (p, p)
        Infinite variance for a parameter that only one block informs.
    """
    scores, grams = merged(scores, grams)
    total = grams.sum(axis=0)
    moves = np.empty_like(scores)
    blind = np.zeros(scores.shape[1], dtype=bool)
    for b in range(scores.shape[0]):
        rest = total - grams[b]
        d = np.sqrt(np.maximum(np.diag(rest), 0.0))
        blind |= d == 0
        unit = np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), 0.0)
        moves[b] = unit * (np.linalg.pinv(rest * np.outer(unit, unit)) @ (unit * scores[b]))
    n_blocks = scores.shape[0]
    centred = moves - moves.mean(axis=0)
    cov = (n_blocks - 1) / n_blocks * centred.T @ centred
    cov = 0.5 * (cov + cov.T)
    cov[blind, :] = cov[:, blind] = 0.0
    cov[blind, blind] = np.inf
    return np.asarray(cov)
#: An unknown within this relative distance of its bound is reported as active.
_ACTIVE_TOL = 1e-9
_CHUNK = 262144


@dataclass(frozen=True)
class Compressed(Record):
    """Sufficient statistics of a least-squares problem ``A x ≈ b``.

    Attributes
    ----------
    gram : ndarray, shape (p+1, p+1)
        ``[A b]ᵀ [A b]``.
    n_rows : int
    names : tuple of str
        Names of the p unknowns.
    blocks : ndarray of shape (B, p, p+1), or None
        Each block's ``[A_bᵀA_b | A_bᵀb_b]`` (for the sandwich covariance), when kept.
    """

    gram: np.ndarray
    n_rows: int
    names: tuple[str, ...]
    blocks: np.ndarray | None = None

    def __add__(self, other: Compressed) -> Compressed:
        if self.names != other.names:
            raise DataError(f"cannot merge problems in {self.names} and {other.names}")
        blocks = (None if self.blocks is None or other.blocks is None
                  else np.concatenate([self.blocks, other.blocks]))
        return Compressed(self.gram + other.gram, self.n_rows + other.n_rows, self.names,
                          blocks)


def compress(a: np.ndarray, b: np.ndarray, names: Sequence[str], *,
             chunk: int = _CHUNK, block: int | None = None) -> Compressed:
    """Accumulate ``[A b]ᵀ[A b]`` in one pass over the rows.

    Parameters
    ----------
    a : ndarray, shape (N, p)
    b : ndarray, shape (N,)
    names : sequence of p str
    chunk : int, optional
        Rows per block of the accumulation (memory against BLAS efficiency).
    block : int, optional
        Also keep each run of ``block`` rows' own statistics (the last one shorter), for
        the sandwich covariance.

    Returns
    -------
    Compressed

    Raises
    ------
    DataError
        Arrays of the wrong shapes, or names that do not match the columns.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 2 or b.shape != (a.shape[0],):
        raise DataError(f"regressors: expected A of shape (N, p) and b of shape (N,), got "
                        f"{a.shape} and {b.shape}")
    if a.shape[1] != len(names):
        raise DataError(f"regressors: {a.shape[1]} columns but {len(names)} names")
    p = a.shape[1]
    g = np.zeros((p + 1, p + 1))
    for s in range(0, a.shape[0], chunk):
        ac, bc = a[s:s + chunk], b[s:s + chunk]
        g[:p, :p] += ac.T @ ac
        g[:p, p] += ac.T @ bc
        g[p, p] += bc @ bc
    g[p, :p] = g[:p, p]
    blocks = None
    if block is not None:
        ab = np.column_stack([a, b])
        starts = range(0, a.shape[0], block)
        blocks = np.array([a[s:s + block].T @ ab[s:s + block] for s in starts]).reshape(-1, p, p + 1)
    return Compressed(g, int(a.shape[0]), tuple(names), blocks)


def compress_instrumented(a: np.ndarray, b: np.ndarray, z: np.ndarray, names: Sequence[str],
                          *, block: int | None = None) -> tuple[Compressed, Compressed]:
    """Instrumental variables posed as a least-squares problem (two-stage least squares).

    When the regressors A carry noise correlated with b's, least squares is biased
    (errors in variables). With instruments Z (N, q ≥ p) correlated with A's signal but
    not with the noise, the 2SLS estimate is the least-squares solution of
    ``Â x ≈ b`` with ``Â = Z (ZᵀZ)⁻¹ ZᵀA``: its sufficient statistics come from one pass
    over ``[A Z b]`` (:func:`compress`), so bounds are posed exactly as for plain least
    squares (:func:`solve_bounded`).

    Parameters
    ----------
    a : ndarray, shape (N, p)
        Regressors (with noise).
    b : ndarray, shape (N,)
        Right-hand side.
    z : ndarray, shape (N, q), q >= p
        Instruments.
    names : sequence of p str
        Names of the unknowns.
    block : int, optional
        Keep each block's statistics for the sandwich covariance: the instrumented
        problem's blocks are ``Πᵀ Z_bᵀ [A_b b_b]`` with ``Π = (ZᵀZ)⁻¹ZᵀA``, so that its scores
        are the 2SLS scores ``Â_bᵀ (A_b x − b_b)`` of the original residual.

    Raises
    ------
    DataError
        Instruments of the wrong shape.
    IdentificationError
        Linearly dependent instruments.

    Returns
    -------
    instrumented : Compressed
        The Gram of ``[Â b]``.
    plain : Compressed
        The Gram of ``[A b]``, for the residual ``b − A x`` (:func:`with_residuals_of`).
    """
    a = np.asarray(a, dtype=float)
    z = np.asarray(z, dtype=float)
    p, q = a.shape[1], z.shape[1]
    if z.shape[0] != a.shape[0] or q < p:
        raise DataError(f"instruments: expected shape ({a.shape[0]}, >= {p}), got {z.shape}")
    full = compress(np.column_stack([a, z]), b, tuple(names) + tuple(f"z{i}" for i in range(q)),
                    block=block)
    g = full.gram
    ia, iz = np.arange(p), np.arange(p, p + q)
    zz = g[np.ix_(iz, iz)]
    za = g[np.ix_(iz, ia)]
    zb = g[iz, p + q]
    try:
        proj = np.linalg.solve(zz, za)  # Π = (ZᵀZ)⁻¹ZᵀA
    except np.linalg.LinAlgError:
        raise IdentificationError("the instruments are linearly dependent in this log") from None
    h, hb = za.T @ proj, proj.T @ zb
    two = np.zeros((p + 1, p + 1))
    two[:p, :p], two[:p, p], two[p, :p], two[p, p] = h, hb, hb, g[p + q, p + q]
    keep = np.concatenate([ia, [p + q]])
    blocks = None
    if full.blocks is not None:  # rows z of each block's [A Z]ᵀ[A Z b], columns a and b
        zab = full.blocks[:, p:, :][:, :, np.concatenate([ia, [p + q]])]
        blocks = np.einsum("qp,bqk->bpk", proj, zab)
    return (Compressed(two, full.n_rows, tuple(names), blocks),
            Compressed(g[np.ix_(keep, keep)], full.n_rows, tuple(names)))


@dataclass(frozen=True)
class LeastSquaresSolution(Record):
    """Result of :func:`solve_bounded`.

    Attributes
    ----------
    x : ndarray, shape (p,)
    covariance : ndarray, shape (p, p)
        The sandwich of the block scores when the data kept enough blocks, else
        ``σ² (AᵀA)⁻¹`` with ``σ² = rss/(N − p)`` (white-residual assumption).
    rss : float
        Residual sum of squares.
    b_norm2 : float
        ``‖b‖²``.
    n_rows : int
    condition_number : float
        Of the equilibrated regressor matrix.
    status : str
        cvxpy status.
    solve_time : float
        Solver wall time [s].
    active : tuple of str
        Unknowns that ended on a bound.
    covariance_kind : {"blocks", "white"}
        Which covariance it is.
    """

    x: np.ndarray
    covariance: np.ndarray
    rss: float
    b_norm2: float
    n_rows: int
    condition_number: float
    status: str
    solve_time: float
    active: tuple[str, ...]
    covariance_kind: str = "white"

    @property
    def stderr(self) -> np.ndarray:
        return np.asarray(np.sqrt(np.maximum(np.diag(self.covariance), 0.0)))


def _equilibrated(gram: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Column scales d = 1/√diag, the equilibrated Gram ``d G d`` and its eigen-decomposition."""
    d = 1.0 / np.sqrt(np.diag(gram))
    gs = gram * np.outer(d, d)
    eig, vec = np.linalg.eigh(gs)
    return d, gs, eig, vec


def condition_number(gram: np.ndarray) -> float:
    """Condition number of the regressor matrix whose Gram matrix is ``gram``, after its
    columns are scaled to unit norm (inf when singular).

    Parameters
    ----------
    gram : ndarray, shape (p, p)
        ``AᵀA``.

    Returns
    -------
    float
    """
    if not np.all(np.diag(gram) > 0):  # a zero column: singular (and not scalable)
        return math.inf
    eig = _equilibrated(gram)[2]
    return math.sqrt(eig[-1] / eig[0]) if eig[0] > 0 else math.inf


@lru_cache(maxsize=64)
def _problem(p: int, bounded: tuple[bool, ...]) -> tuple[Any, Any, Any, Any, Any]:
    z = cp.Variable(p)
    r = cp.Parameter((p, p))
    y = cp.Parameter(p)
    lb = cp.Parameter(p)
    cons = [z[i] >= lb[i] for i in range(p) if bounded[i]]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(r @ z - y)), cons)
    return prob, z, r, y, lb


def solve_bounded(data: Compressed, lower: Sequence[float | None], *,
                  remedy: Callable[[str], str] | None = None) -> LeastSquaresSolution:
    """``min ‖A x − b‖²`` subject to ``x_i >= lower_i`` (None: free), with Clarabel.

    Parameters
    ----------
    data : Compressed
        The problem's sufficient statistics.
    lower : sequence of float or None, length p
        Lower bound of each unknown (None: unbounded).
    remedy : callable, optional
        From an unknown's name to what the command can do about it (an option it has),
        for the message of a refusal.

    Returns
    -------
    LeastSquaresSolution

    Raises
    ------
    IdentificationError
        Rank-deficient or too ill-conditioned regressors (names the weakest direction),
        or a solver status other than optimal.
    """
    p = len(data.names)
    g = data.gram
    diag = np.diag(g)[:p]
    if data.n_rows <= p:
        raise IdentificationError(f"{data.n_rows} samples for {p} unknowns; record a longer log")
    zero = [nm for nm, d in zip(data.names, diag) if not d > 0]
    if zero:
        raise IdentificationError(
            f"the regressor {', '.join(zero)} is identically zero in this log; excite the "
            f"motion that reveals it (or leave it out)")
    d, gs, eig, vec = _equilibrated(g[:p, :p])
    cond = math.sqrt(eig[-1] / eig[0]) if eig[0] > 0 else math.inf
    if not cond < MAX_REGRESSOR_CONDITION:
        weak = vec[:, 0]
        order = np.argsort(-np.abs(weak))
        pair = [data.names[i] for i in order[:2]]
        fixes = list(dict.fromkeys(remedy(n) for n in pair)) if remedy is not None else []
        raise IdentificationError(
            f"the regressors are rank-deficient (condition number {cond:.3g}): the log does "
            f"not tell {' and '.join(pair)} apart; {''.join(f + ', ' for f in fixes)}"
            f"{'or ' if fixes else ''}change the excitation so that they vary independently")
    bs = g[:p, p] * d
    rfac = np.linalg.cholesky(gs).T
    y = np.linalg.solve(rfac.T, bs)
    bounded = tuple(lb is not None for lb in lower)
    prob, z, rp, yp, lbp = _problem(p, bounded)
    rp.value = rfac
    yp.value = y
    lbp.value = np.array([0.0 if lb is None else lb / di for lb, di in zip(lower, d)])
    t0 = _time.perf_counter()
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.SolverError as exc:
        raise IdentificationError(f"the solver failed ({exc}); check the log's excitation") from None
    elapsed = _time.perf_counter() - t0
    if prob.status != cp.OPTIMAL:
        raise IdentificationError(
            f"the least-squares solver ended with status {prob.status!r}; the problem is badly "
            f"posed for this log (check bounds and excitation)")
    x = np.asarray(z.value) * d
    xt = np.concatenate([x, [-1.0]])
    rss = max(float(xt @ g @ xt), 0.0)
    sigma2 = rss / (data.n_rows - p)
    rinv = np.linalg.inv(rfac)
    inverse = (rinv @ rinv.T) * np.outer(d, d)
    cov, kind = sigma2 * inverse, "white"
    if data.blocks is not None and data.blocks.shape[0] >= MIN_BLOCKS:
        scores = data.blocks[:, :, :p] @ x - data.blocks[:, :, p]
        cov, kind = sandwich(inverse, scores), "blocks"
    active = tuple(nm for nm, lb, xi, di in zip(data.names, lower, x, d)
                   if lb is not None
                   and abs(xi - lb) <= _ACTIVE_TOL * (max(1.0, abs(lb)) + d.max()))
    return LeastSquaresSolution(x=x, covariance=cov, rss=rss, b_norm2=float(g[p, p]),
                                n_rows=data.n_rows, condition_number=cond,
                                status=str(prob.status), solve_time=elapsed, active=active,
                                covariance_kind=kind)


def with_residuals_of(sol: LeastSquaresSolution, plain: Compressed) -> LeastSquaresSolution:
    """A 2SLS solution with its residual taken as ``b − A x`` (the original regressors)
    and the covariance ``σ² (ÂᵀÂ)⁻¹`` scaled to that residual's variance.

    Parameters
    ----------
    sol : LeastSquaresSolution
        The solution of the instrumented problem.
    plain : Compressed
        The Gram of the original ``[A b]``.

    Returns
    -------
    LeastSquaresSolution
        Same ``x``; ``rss`` and ``covariance`` from ``b − A x``.
    """
    xt = np.concatenate([sol.x, [-1.0]])
    rss = max(float(xt @ plain.gram @ xt), 0.0)
    if sol.covariance_kind == "blocks":  # the 2SLS scores already use b − A x
        return dataclasses.replace(sol, rss=rss)
    scale = rss / sol.rss if sol.rss > 0 else 1.0
    return dataclasses.replace(sol, rss=rss, covariance=sol.covariance * scale)
