"""Charts as inline SVG text: axes with round ticks (linear or logarithmic), lines, shaded
bands, points with error bars and vertical markers. Nothing is fetched to draw them: a
report page holds its figures whole."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape

import numpy as np

__all__ = ["Axis", "Chart", "Line", "Band", "Points", "chart_svg", "nice_ticks", "thinned"]

#: Colours of successive series (colour-blind safe, Okabe–Ito).
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")
#: The most points a line keeps (a long log is thinned to its envelope).
MAX_POINTS = 2000


@dataclass(frozen=True)
class Axis:
    """One axis.

    Parameters
    ----------
    label : str
    log : bool, optional
        Logarithmic.
    integer : bool, optional
        Ticks at integers only (window indices).
    """

    label: str
    log: bool = False
    integer: bool = False


@dataclass(frozen=True)
class Line:
    """A polyline through (x, y); NaN breaks it.

    Parameters
    ----------
    x, y : ndarray, shape (N,)
    label : str
        In the legend ("" for none).
    colour : str, optional
        CSS colour (default the palette's next).
    width : float, optional
        Stroke width [px].
    """

    x: np.ndarray
    y: np.ndarray
    label: str
    colour: str = ""
    width: float = 1.2


@dataclass(frozen=True)
class Band:
    """A shaded band between ``lo`` and ``hi`` over ``x``.

    Parameters
    ----------
    x, lo, hi : ndarray, shape (N,)
    label : str
    colour : str, optional
    """

    x: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    label: str
    colour: str = "#0072B2"


@dataclass(frozen=True)
class Points:
    """Markers at (x, y) with error bars.

    Parameters
    ----------
    x, y : ndarray, shape (N,)
    label : str
    err : ndarray, shape (N,), optional
        Half-widths of the error bars (NaN: none).
    hollow : ndarray of bool, shape (N,), optional
        Markers drawn open (windows not used).
    colour : str, optional
    """

    x: np.ndarray
    y: np.ndarray
    label: str
    err: np.ndarray | None = None
    hollow: np.ndarray | None = None
    colour: str = "#0072B2"


@dataclass(frozen=True)
class Chart:
    """A chart.

    Parameters
    ----------
    x, y : Axis
    lines : sequence of Line, optional
    bands : sequence of Band, optional
    points : sequence of Points, optional
    markers : sequence of (float, str), optional
        Vertical lines at x, their text shown on hover (alarms).
    title : str, optional
    """

    x: Axis
    y: Axis
    lines: Sequence[Line] = ()
    bands: Sequence[Band] = ()
    points: Sequence[Points] = ()
    markers: Sequence[tuple[float, str]] = field(default_factory=tuple)
    title: str = ""


def nice_ticks(lo: float, hi: float, count: int = 6) -> list[float]:
    """Round tick values spanning [lo, hi] (1, 2 or 5 times a power of ten apart).

    Parameters
    ----------
    lo, hi : float
    count : int, optional
        About how many ticks.

    Returns
    -------
    list of float

    Examples
    --------
    >>> from flexsense.report.svg import nice_ticks
    >>> nice_ticks(0.0, 1.0)
    [0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
    """
    if not hi > lo:
        return [lo]
    raw = (hi - lo) / max(count - 1, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1, 2, 5, 10) if m * power >= raw)
    first = math.ceil(lo / step - 1e-9)
    return [k * step for k in range(first, int(math.floor(hi / step + 1e-9)) + 1)]


def thinned(x: np.ndarray, y: np.ndarray, limit: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``limit`` points of (x, y): each of ``limit / 2`` buckets by its minimum and
    maximum, so a long log's peaks stay in the figure.

    Parameters
    ----------
    x, y : ndarray, shape (N,)
    limit : int, optional

    Returns
    -------
    (ndarray, ndarray)
    """
    if x.size <= limit:
        return x, y
    edges = np.linspace(0, x.size, limit // 2 + 1).astype(int)
    keep: list[int] = []
    for a, b in zip(edges[:-1], edges[1:]):
        seg = y[a:b]
        if seg.size and np.any(np.isfinite(seg)):
            keep += sorted({a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))})
    idx = np.asarray(keep)
    return x[idx], y[idx]


W, H, LEFT, RIGHT, TOP, BOTTOM = 760, 300, 78, 16, 30, 46


def _range(values: list[np.ndarray], log: bool) -> tuple[float, float]:
    finite = np.concatenate([v[np.isfinite(v) & ((v > 0) if log else True)] for v in values]
                            or [np.zeros(0)])
    if finite.size == 0:
        return (1.0, 10.0) if log else (0.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    if log:
        return math.log10(lo), math.log10(hi) if hi > lo else math.log10(lo) + 1
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.1, 1e-12)
    return lo - pad, hi + pad


def _ticks(lo: float, hi: float, axis: Axis) -> list[tuple[float, str]]:
    if axis.log:
        return [(float(k), f"{10.0 ** k:g}") for k in range(math.ceil(lo), math.floor(hi) + 1)]
    ticks = nice_ticks(lo, hi)
    if axis.integer:
        ticks = [t for t in ticks if abs(t - round(t)) < 1e-9] or [float(round(lo))]
    return [(t, f"{t:.4g}") for t in ticks]


class _Frame:
    """The data-to-pixel maps of one chart."""

    def __init__(self, chart: Chart, xs: list[np.ndarray], ys: list[np.ndarray]) -> None:
        self.chart = chart
        self.xr, self.yr = _range(xs, chart.x.log), _range(ys, chart.y.log)

    def px(self, x: np.ndarray) -> np.ndarray:
        v = np.log10(np.where(x > 0, x, np.nan)) if self.chart.x.log else x
        lo, hi = self.xr
        return LEFT + (v - lo) / (hi - lo or 1.0) * (W - LEFT - RIGHT)

    def py(self, y: np.ndarray) -> np.ndarray:
        v = np.log10(np.where(y > 0, y, np.nan)) if self.chart.y.log else y
        lo, hi = self.yr
        return H - BOTTOM - (v - lo) / (hi - lo or 1.0) * (H - TOP - BOTTOM)


def _axes(f: _Frame) -> list[str]:
    c = f.chart
    out = [f'<rect x="{LEFT}" y="{TOP}" width="{W - LEFT - RIGHT}" height="{H - TOP - BOTTOM}" '
           f'fill="none" stroke="#444"/>']
    for v, text in _ticks(*f.xr, c.x):
        x = float(f.px(np.array([10.0 ** v if c.x.log else v]))[0])
        out.append(f'<line x1="{x:.1f}" y1="{H - BOTTOM}" x2="{x:.1f}" y2="{TOP}" '
                   f'stroke="#ddd"/><text x="{x:.1f}" y="{H - BOTTOM + 16}" '
                   f'text-anchor="middle">{escape(text)}</text>')
    for v, text in _ticks(*f.yr, c.y):
        y = float(f.py(np.array([10.0 ** v if c.y.log else v]))[0])
        out.append(f'<line x1="{LEFT}" y1="{y:.1f}" x2="{W - RIGHT}" y2="{y:.1f}" '
                   f'stroke="#ddd"/><text x="{LEFT - 6}" y="{y + 4:.1f}" '
                   f'text-anchor="end">{escape(text)}</text>')
    out.append(f'<text x="{(LEFT + W - RIGHT) / 2}" y="{H - 8}" text-anchor="middle">'
               f'{escape(c.x.label)}</text>')
    out.append(f'<text transform="translate(16 {(TOP + H - BOTTOM) / 2}) rotate(-90)" '
               f'text-anchor="middle">{escape(c.y.label)}</text>')
    if c.title:
        out.append(f'<text x="{LEFT}" y="18" font-weight="bold">{escape(c.title)}</text>')
    return out


def _path(xp: np.ndarray, yp: np.ndarray) -> str:
    """An SVG path's data through the finite points, broken at the others."""
    parts, pen = [], "M"
    for x, y in zip(xp, yp):
        if math.isfinite(x) and math.isfinite(y):
            parts.append(f"{pen}{x:.1f} {y:.1f}")
            pen = "L"
        else:
            pen = "M"
    return " ".join(parts)


def _marks(f: _Frame) -> list[str]:
    c, out = f.chart, []
    for b in c.bands:
        x, lo = thinned(b.x, b.lo)
        _, hi = thinned(b.x, b.hi)
        xp = f.px(x)
        poly = " ".join(f"{a:.1f},{v:.1f}" for a, v in zip(np.r_[xp, xp[::-1]],
                                                          np.r_[f.py(lo), f.py(hi)[::-1]])
                        if math.isfinite(a) and math.isfinite(v))
        out.append(f'<polygon points="{poly}" fill="{b.colour}" fill-opacity="0.2" stroke="none"/>')
    for k, ln in enumerate(c.lines):
        x, y = thinned(ln.x, ln.y)
        out.append(f'<path d="{_path(f.px(x), f.py(y))}" fill="none" stroke="'
                   f'{ln.colour or PALETTE[k % len(PALETTE)]}" stroke-width="{ln.width}"/>')
    for p in c.points:
        xp, yp = f.px(p.x), f.py(p.y)
        hollow = np.zeros(p.x.size, bool) if p.hollow is None else p.hollow
        for i in range(p.x.size):
            if not (math.isfinite(xp[i]) and math.isfinite(yp[i])):
                continue
            if p.err is not None and math.isfinite(p.err[i]):
                y0, y1 = f.py(np.array([p.y[i] - p.err[i], p.y[i] + p.err[i]]))
                out.append(f'<line x1="{xp[i]:.1f}" y1="{y0:.1f}" x2="{xp[i]:.1f}" '
                           f'y2="{y1:.1f}" stroke="{p.colour}"/>')
            fill = "white" if hollow[i] else p.colour
            out.append(f'<circle cx="{xp[i]:.1f}" cy="{yp[i]:.1f}" r="3" fill="{fill}" '
                       f'stroke="{p.colour}"/>')
    for at, text in c.markers:
        xm = float(f.px(np.array([at]))[0])
        out.append(f'<line x1="{xm:.1f}" y1="{TOP}" x2="{xm:.1f}" y2="{H - BOTTOM}" '
                   f'stroke="#C00" stroke-width="1.5"><title>{escape(text)}</title></line>')
    return out


def _legend(c: Chart) -> list[str]:
    names = ([(ln.label, ln.colour or PALETTE[k % len(PALETTE)]) for k, ln in enumerate(c.lines)]
             + [(b.label, b.colour) for b in c.bands] + [(p.label, p.colour) for p in c.points])
    out, x = [], W - RIGHT - 8
    for label, colour in reversed([n for n in names if n[0]]):
        x -= 12 + 7 * len(label)
        out.append(f'<rect x="{x}" y="{TOP + 6}" width="9" height="9" fill="{colour}"/>'
                   f'<text x="{x + 12}" y="{TOP + 14}">{escape(label)}</text>')
    return out


def chart_svg(chart: Chart) -> str:
    """``chart`` as one ``<svg>`` element (its own size, scalable with the page).

    Parameters
    ----------
    chart : Chart

    Returns
    -------
    str
    """
    xs = [np.asarray(v, dtype=float) for v in
          [*(ln.x for ln in chart.lines), *(b.x for b in chart.bands), *(p.x for p in chart.points),
           np.array([m for m, _ in chart.markers], dtype=float)]]
    ys = [np.asarray(v, dtype=float) for v in
          [*(ln.y for ln in chart.lines), *(b.lo for b in chart.bands),
           *(b.hi for b in chart.bands),
           *((p.y - p.err if p.err is not None else p.y) for p in chart.points),
           *((p.y + p.err if p.err is not None else p.y) for p in chart.points)]]
    frame = _Frame(chart, xs, ys)
    body = _axes(frame) + _marks(frame) + _legend(chart)
    return (f'<svg class="chart" viewBox="0 0 {W} {H}" xmlns="http://www.w3.org/2000/svg" '
            f'role="img" aria-label="{escape(chart.title or chart.y.label)}" '
            f'font-family="sans-serif" font-size="11">' + "".join(body) + "</svg>")
