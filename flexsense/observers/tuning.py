"""The torque model's intensity, the current noise and the input's delay from the log:
the maximum of the innovations' likelihood (prediction-error method) of the steady-state
Kalman filter.

For a model whose noise is right, the filter's innovations ``e[k] = y[k] − C x[k|k−1]``
are white with covariance ``S = C P_pred Cᵀ + R``, and the log-likelihood of the log is
``−½ Σ_k (log det S + e[k]ᵀ S⁻¹ e[k])`` (up to a constant). The steady-state design makes
each evaluation one Riccati solution and one pass of the modal filter. A positive scalar
of the design (:func:`tune_scalar`: the intensity, or the current sensor's noise σ) is
searched on log10, over :data:`DECADES` decades either side of its default on a
grid of :data:`GRID_POINTS` (extended by half its width, up to :data:`MAX_EXTENSIONS`
times, while the best point lies at its edge: an axis in newtons needs intensities far
above those of a small motor in N·m) and cut at a ceiling where one is given (the grid then
ends on it, and extends upward as far as it: :func:`search_scalar`), then refined by a
bounded scalar search within one grid step of the best point to :data:`REFINE_TOLERANCE` —
deterministic: the same log gives the same number. The first :data:`SKIP_SECONDS` of
innovations (the filter's start) are left out, and at most :data:`TUNE_ROWS` rows are
read (the cost stays bounded on a long log); the grid, which only finds the basin a decade
apart, reads the first :data:`GRID_ROWS` of them, and its best point, the default and the
refinement are costed on them all. The innovations' whiteness is taken from the same passes
as their likelihood. The result records the likelihood per sample, its gain over the
default (which decides adoption: :data:`MIN_GAIN`), whether the optimum sits at the
search's edge or its ceiling, and the lag-1 autocorrelation of the normalised innovations
(their whiteness: near 0 for a right model; negative, an estimate that follows the
encoder's noise).

The delay between the input column and the encoder (drives log them from different tasks)
is found the same way, :func:`flexsense.io.delay.tune_delay` over this module's
:func:`innovations_cost`.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ..errors import DataError, ObserverDesignError
from ..plant.parameters import Plant
from ..records import Record
from .kalman import KalmanDesign, SteadyStateKalman

__all__ = ["Tuning", "ScalarSearch", "SearchRows", "SearchRange", "tune_scalar", "innovations_cost",
           "search_rows", "search_scalar", "sample_costs", "DECADES", "GRID_POINTS",
           "MAX_EXTENSIONS", "TUNE_ROWS", "GRID_ROWS", "SKIP_SECONDS", "REFINE_TOLERANCE",
           "MIN_GAIN"]

#: Search range either side of the start [decades], its grid, and how many times it is
#: extended by half its width where the maximum lies at its edge.
DECADES = 6.0
GRID_POINTS = 13
MAX_EXTENSIONS = 2
#: The least log-likelihood per sample the tuned value must gain over the default to be
#: adopted (``torque_intensity="auto"``): a gain smaller than that is
#: the likelihood fitting what the model misses, not the torque (the cases that decided
#: it: ``python benchmarks/bench_tuning.py``).
MIN_GAIN = 0.01
#: The refinement's tolerance on log10 of the scalar: a hundredth of a decade (2 % of the
#: intensity) moves the estimate far less than the noise of the likelihood's optimum.
REFINE_TOLERANCE = 0.01
#: Rows read at most, the rows the grid reads (it finds the basin, a decade apart; the
#: refinement reads them all), and the start left out of the likelihood [s].
TUNE_ROWS = 1 << 17
GRID_ROWS = 1 << 15
SKIP_SECONDS = 0.2


@dataclass(frozen=True)
class Tuning(Record):
    """The chosen scalar and how it was found.

    Attributes
    ----------
    value : float
        At the likelihood's maximum (the intensity in its kind's unit, or σ [A]).
    log_likelihood : float
        Per sample, at the maximum (up to a constant).
    gain : float
        The log-likelihood per sample gained over the search's centre (the kind's default).
    whiteness : float
        Lag-1 autocorrelation of the normalised innovations (0 for white ones).
    start_whiteness : float
        The same at the search's centre (the default the value is compared with; NaN
        where it gives no design).
    at_bound : bool
        The maximum lies at the edge of the search: the log does not bound the intensity.
    designed, searched : int
        The search's grid points that gave a design, and all of them (few designs: the
        likelihood was compared over too little to choose by it).
    evaluations : int
    seconds : float
    ceiling : float
        The largest value searched (inf: none).
    at_ceiling : bool
        The maximum lies at ``ceiling``: the likelihood would take the value higher than
        the search allows.
    """

    value: float
    log_likelihood: float
    gain: float
    whiteness: float
    start_whiteness: float
    at_bound: bool
    designed: int
    searched: int
    evaluations: int
    seconds: float
    ceiling: float = math.inf
    at_ceiling: bool = False


@dataclass(frozen=True)
class SearchRows:
    """The rows a search runs the filter over, as :meth:`.SteadyStateKalman.run` takes
    them.

    Attributes
    ----------
    current, friction_sign : ndarray, shape (N,)
    position : ndarray, shape (N,) or (N, n_y)
    loads : ndarray, shape (N, n_l), or None
    """

    current: np.ndarray
    position: np.ndarray
    friction_sign: np.ndarray
    loads: np.ndarray | None = None

    def head(self, rows: int) -> SearchRows:
        """The first ``rows`` rows.

        Parameters
        ----------
        rows : int

        Returns
        -------
        SearchRows
        """
        return SearchRows(self.current[:rows], self.position[:rows], self.friction_sign[:rows],
                          None if self.loads is None else self.loads[:rows])


def innovations_cost(plant: Plant, design: KalmanDesign, rows: SearchRows, *,
                     x0: np.ndarray | None = None, skip: int = 0) -> float:
    """The innovations' negative log-likelihood per sample (module notes), the first
    ``skip`` samples left out; inf where it is not finite.

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    rows : SearchRows
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest).
    skip : int, optional

    Returns
    -------
    float
    """
    return _cost(design, _innovations(plant, design, rows, x0, skip))


def sample_costs(plant: Plant, design: KalmanDesign, rows: SearchRows, *,
                 x0: np.ndarray | None = None, skip: int = 0) -> np.ndarray:
    """The innovations' negative log-likelihood of each sample (up to a constant; their
    mean is :func:`innovations_cost`), the first ``skip`` samples left out: two designs
    compared sample by sample, as a test of two hypotheses about the log (Vuong's).

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    rows : SearchRows
    x0 : ndarray, shape (n_x,), optional
        The first predicted state (default rest).
    skip : int, optional

    Returns
    -------
    ndarray, shape (N - skip,)
    """
    normal, chol = _whitened(design, _innovations(plant, design, rows, x0, skip))
    return np.asarray(0.5 * np.sum(normal * normal, axis=0) + np.sum(np.log(np.diag(chol))))


def _innovations(plant: Plant, design: KalmanDesign, rows: SearchRows,
                 x0: np.ndarray | None, skip: int) -> np.ndarray:
    """The filter's innovations over ``rows``, the first ``skip`` left out."""
    kf = SteadyStateKalman(plant, design)
    kf.reset(x0)
    return np.asarray(
        kf.innovations(rows.current, rows.position, rows.friction_sign, rows.loads)[skip:])


def _covariance(design: KalmanDesign) -> np.ndarray:
    """The innovations' covariance ``C P_pred Cᵀ + R`` where the model is right."""
    return np.asarray(design.c @ design.p_pred @ design.c.T + design.r)


def _whitened(design: KalmanDesign, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Innovations ``e`` normalised by their covariance's Cholesky factor (shape (n_y, N)),
    and the factor."""
    chol = np.linalg.cholesky(_covariance(design))
    return np.linalg.solve(chol, e.T), chol


def _cost(design: KalmanDesign, e: np.ndarray) -> float:
    """The negative log-likelihood per sample of innovations ``e`` (inf where not finite)."""
    cov = _covariance(design)
    sign, logdet = np.linalg.slogdet(cov)
    if sign <= 0 or e.shape[0] == 0:
        return math.inf
    quad = float(np.sum(np.linalg.solve(cov, e.T) * e.T))
    value = 0.5 * (e.shape[0] * logdet + quad) / e.shape[0]
    return value if math.isfinite(value) else math.inf


def _lag1(design: KalmanDesign, e: np.ndarray) -> float:
    """The lag-1 autocorrelation of the normalised innovations ``e``, averaged over the
    measurements (0 for white ones)."""
    normal, _ = _whitened(design, e)
    return float(np.mean([np.corrcoef(w[:-1], w[1:])[0, 1] for w in normal]))


def _grid_minimum(cost: Callable[[float], float], centre: float, *, decades: float = DECADES,
                 points: int = GRID_POINTS, top: float = math.inf, bottom: float = -math.inf
                 ) -> tuple[np.ndarray, list[float], int]:
    """The grid over log10 of a positive scalar (module notes), extended where its least
    cost lies at an edge (upward as far as ``top`` where that is finite), and cut at
    ``top`` and ``bottom`` (which it then ends on).

    Parameters
    ----------
    cost : callable
        ``cost(log10 value)``; inf where the value gives no design.
    centre : float
        log10 of the search's centre.
    decades : float, optional
        The grid's reach either side of the centre.
    points : int, optional
        The grid's points (odd: the centre is one).
    top, bottom : float, optional
        log10 of the largest value searched (the ceiling) and of the least.

    Returns
    -------
    points : ndarray
        The grid's log10 values, ascending.
    costs : list of float
    best : int
        The least cost's index.

    Raises
    ------
    ObserverDesignError
        No point of the grid has a finite cost.
    """
    grid = _within(np.linspace(centre - decades, centre + decades, points), bottom, top)
    step = 2.0 * decades / (points - 1)
    values = [cost(g) for g in grid]
    best = int(np.argmin(values))
    down = up = 0  # extensions each way: upward without a limit below a ceiling
    while not 0 < best < len(grid) - 1:
        # at an end the grid extends beyond, unless a bound is there
        blocked = (grid[0] <= bottom or down == MAX_EXTENSIONS) if best == 0 else (
            grid[-1] >= top or (up == MAX_EXTENSIONS and not math.isfinite(top)))
        if blocked:
            break
        down, up = (down + 1, up) if best == 0 else (down, up + 1)
        more = _within(grid[0] - step * np.arange(points // 2, 0, -1), bottom, top) \
            if best == 0 else _within(grid[-1] + step * np.arange(1, points // 2 + 1), bottom, top)
        costs = [cost(g) for g in more]
        if best == 0:
            grid, values = more + grid, costs + values
        else:
            grid, values = grid + more, values + costs
        best = int(np.argmin(values))
    if not math.isfinite(values[best]):
        raise ObserverDesignError("tuning: no value of the search gives a Kalman design")
    return np.array(grid), values, best


def _within(grid: np.ndarray, bottom: float, top: float) -> list[float]:
    """The points of ``grid`` between ``bottom`` and ``top``, with each bound that cuts the
    grid as a point of its own."""
    kept = [float(g) for g in grid if bottom < g < top]
    low = [bottom] if grid[0] <= bottom else []
    high = [top] if grid[-1] >= top and top > bottom else []
    return low + kept + high


def _refined_minimum(cost: Callable[[float], float], grid: np.ndarray, values: list[float],
                    best: int, *, tolerance: float = REFINE_TOLERANCE) -> tuple[float, float]:
    """log10 of the scalar and its cost, refined between the best grid point's neighbours
    where they give a design (a bound where one does not: Brent's parabolas do not take
    infinities, so a failed design between them costs more than the grid's worst).

    Parameters
    ----------
    cost : callable
        As :func:`_grid_minimum`.
    grid, values, best
        What :func:`_grid_minimum` returned.
    tolerance : float, optional
        On log10 of the scalar.

    Returns
    -------
    log_value, least : float
    """
    lo = grid[best - 1] if best > 0 and math.isfinite(values[best - 1]) else grid[best]
    hi = grid[best + 1] if best < len(grid) - 1 and math.isfinite(values[best + 1]) \
        else grid[best]
    log_q, least = float(grid[best]), values[best]
    # a design that fails between two that do costs more than the grid's worst, not inf
    worst = max(v for v in values if math.isfinite(v)) + 1.0

    def finite(x: float) -> float:
        c = cost(x)
        return c if math.isfinite(c) else worst

    if hi > lo:
        found = scipy.optimize.minimize_scalar(finite, bounds=(lo, hi), method="bounded",
                                               options={"xatol": tolerance})
        if found.fun <= least:
            log_q, least = float(found.x), float(found.fun)
    return log_q, least


@dataclass(frozen=True)
class ScalarSearch(Record):
    """A positive scalar's search on log10 (module notes): its grid and the costs there,
    the refined optimum, and how it was found.

    Attributes
    ----------
    grid : ndarray
        log10 of the values tried on the grid, ascending (its extensions included).
    values : list of float
        The cost at each (inf where the value gives no design).
    log_value, least : float
        log10 of the optimum and its cost.
    at_bound : bool
        The optimum lies at the edge of the grid.
    evaluations : int
        Costs evaluated (the grid's and the refinement's).
    at_ceiling : bool
        The optimum lies at the search's ceiling (at its upper edge, where one was given).
    """

    grid: np.ndarray
    values: list[float]
    log_value: float
    least: float
    at_bound: bool
    evaluations: int
    at_ceiling: bool = False


@dataclass(frozen=True)
class SearchRange(Record):
    """Where a scalar's search runs: the grid's reach either side of its centre (its
    points a decade apart at most where :func:`tune_scalar` lays it), and the largest and
    least values searched (the grid is cut at them and ends on them).

    Attributes
    ----------
    decades : float
    ceiling : float
        inf: none.
    floor : float
        0: none.
    """

    decades: float = DECADES
    ceiling: float = math.inf
    floor: float = 0.0


def search_rows(rows: SearchRows, dt: float, limit: int) -> tuple[SearchRows, int]:
    """The first ``limit`` rows a search reads, and the samples of the filter's start its
    cost leaves out (:data:`SKIP_SECONDS`).

    Parameters
    ----------
    rows : SearchRows
    dt : float
        Sample interval [s].
    limit : int
        Rows read at most.

    Returns
    -------
    rows : SearchRows
    skip : int

    Raises
    ------
    DataError
        Fewer than 10 samples after the start left out.
    """
    count = min(len(rows.current), limit)
    skip = int(math.ceil(SKIP_SECONDS / dt))
    if count - skip < 10:
        raise DataError(f"tuning: the log has {count} samples, expected at least "
                        f"{skip + 10} (the first {SKIP_SECONDS:g} s are the filter's start)")
    return rows.head(count), skip


def search_scalar(cost_of: Callable[[KalmanDesign], float],
                  design_for: Callable[[float], KalmanDesign], start: float, *,
                  within: SearchRange = SearchRange(), points: int = GRID_POINTS,
                  tolerance: float = REFINE_TOLERANCE,
                  grid_cost_of: Callable[[KalmanDesign], float] | None = None) -> ScalarSearch:
    """The value of a positive scalar of the design whose design's cost is least: the grid
    on log10 around ``start``, extended at an edge, then the refinement.

    Parameters
    ----------
    cost_of : callable
        ``cost_of(design)`` for a design of the search (the innovations' likelihood, the
        distance to the smoother).
    design_for : callable
        ``design_for(value) -> KalmanDesign``; a value without a design costs inf.
    start : float
        The search's centre.
    within : SearchRange, optional
        The grid's reach either side of the centre, and the values' bounds.
    points : int, optional
        The grid's points.
    tolerance : float, optional
        The refinement's, on log10 of the scalar.
    grid_cost_of : callable, optional
        The grid's cost, where it is cheaper than the refinement's (fewer rows: the grid
        only finds the basin); the grid's best point is then costed again by ``cost_of``.

    Returns
    -------
    ScalarSearch
        Its ``values`` are the grid's costs, its ``least`` the refinement's.

    Raises
    ------
    ObserverDesignError
        No value of the grid gives a design.
    """
    count = [0]

    def costed(of: Callable[[KalmanDesign], float]) -> Callable[[float], float]:
        def cost(log_q: float) -> float:
            count[0] += 1
            try:
                design = design_for(10.0 ** float(log_q))
            except ObserverDesignError:
                return math.inf
            return of(design)
        return cost

    cost = costed(cost_of)
    grid, values, best = _grid_minimum(cost if grid_cost_of is None else costed(grid_cost_of),
                                       math.log10(start), decades=within.decades, points=points,
                                       top=math.log10(within.ceiling), bottom=math.log10(
                                           within.floor) if within.floor > 0 else -math.inf)
    refined = values if grid_cost_of is None else [
        cost(float(g)) if i == best else v for i, (g, v) in enumerate(zip(grid, values))]
    log_q, least = _refined_minimum(cost, grid, refined, best, tolerance=tolerance)
    step = 2.0 * within.decades / (points - 1)
    edge = abs(log_q - grid[0]) < 0.05 * step or abs(log_q - grid[-1]) < 0.05 * step
    top = math.isfinite(within.ceiling) and abs(log_q - math.log10(within.ceiling)) < 0.05 * step
    return ScalarSearch(grid=grid, values=values, log_value=log_q, least=least,
                        at_bound=bool(edge), evaluations=count[0], at_ceiling=bool(top))


def tune_scalar(plant: Plant, design_for: Callable[[float], KalmanDesign], dt: float,
                rows: SearchRows, *, start: float,
                x0: Callable[[KalmanDesign], np.ndarray] | None = None,
                within: SearchRange = SearchRange()) -> Tuning:
    """A positive scalar of the design — the torque model's intensity, the current
    noise — by maximum likelihood (module notes).

    Parameters
    ----------
    plant : Plant
    design_for : callable
        ``design_for(value) -> KalmanDesign``: every other design choice fixed.
    dt : float
        Sample interval [s].
    rows : SearchRows
    start : float
        The centre of the search (its default: the kind's intensity, 1 mA).
    x0 : callable, optional
        ``x0(design)``: the first predicted state (default rest).
    within : SearchRange, optional
        The grid's reach and the values' bounds (its points a decade apart at most).

    Returns
    -------
    Tuning

    Raises
    ------
    DataError
        A log too short to tune on (fewer than 10 samples after the start left out).
    ObserverDesignError
        No value of the search gives a design.
    """
    t0 = _time.perf_counter()
    head, skip = search_rows(rows, dt, TUNE_ROWS)
    designs: dict[float, KalmanDesign] = {}  # each value's, once (the grid's best is costed twice)
    # id(design) → lag-1 of its innovations over ``head``: ``designs`` keeps every design
    # alive, so no id is reused
    whiteness: dict[int, float] = {}

    def design_of(value: float) -> KalmanDesign:
        if value not in designs:
            designs[value] = design_for(value)
        return designs[value]

    def likelihood(design: KalmanDesign) -> float:
        e = _innovations(plant, design, head, None if x0 is None else x0(design), skip)
        cost = _cost(design, e)
        whiteness[id(design)] = _lag1(design, e) if math.isfinite(cost) else math.nan
        return cost

    coarse = len(head.current) > GRID_ROWS  # the grid on the first rows, the optimum on all
    grid_rows = head.head(GRID_ROWS)
    found = search_scalar(likelihood, design_of, start, grid_cost_of=(lambda design: (
        innovations_cost(plant, design, grid_rows, x0=None if x0 is None else x0(design),
                         skip=skip))) if coarse else None, within=within,
                         points=max(GRID_POINTS, 2 * math.ceil(within.decades) + 1))
    nearest = int(np.argmin(np.abs(found.grid - math.log10(start))))
    at_centre = found.values[nearest]
    centre = designs.get(10.0 ** float(found.grid[nearest]))  # None: it gave no design
    if coarse and centre is not None:  # the default's likelihood on the optimum's rows
        at_centre = likelihood(centre)
    optimum = designs.get(10.0 ** float(found.log_value))
    return Tuning(value=10.0 ** float(found.log_value), log_likelihood=-found.least,
                  gain=at_centre - found.least if math.isfinite(at_centre) else math.inf,
                  whiteness=math.nan if optimum is None else whiteness.get(id(optimum), math.nan),
                  start_whiteness=whiteness.get(id(centre), math.nan) if centre is not None and
                  math.isfinite(at_centre) else math.nan,
                  at_bound=found.at_bound, designed=sum(map(math.isfinite, found.values)),
                  searched=len(found.values), evaluations=found.evaluations,
                  seconds=_time.perf_counter() - t0, ceiling=within.ceiling,
                  at_ceiling=found.at_ceiling)


