"""The report's HTML: one self-contained page (inline style and SVG; no script, font or
image is fetched), readable on a laptop's screen and printable."""

from __future__ import annotations

import math
from collections.abc import Sequence
from html import escape

__all__ = ["page", "table", "section", "fmt", "status_cell", "STYLE"]

STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5rem auto; max-width: 62rem;
       padding: 0 1rem; color: #222; line-height: 1.4; }
h1 { font-size: 1.5rem; } h2 { font-size: 1.2rem; border-bottom: 1px solid #ccc;
     padding-bottom: .2rem; margin-top: 2rem; } h3 { font-size: 1.05rem; }
table { border-collapse: collapse; margin: .5rem 0 1rem; font-size: .85rem; }
th, td { border: 1px solid #ccc; padding: .2rem .45rem; text-align: left;
         vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.ok { color: #1a7f37; } .warning { color: #9a6700; font-weight: bold; }
.failed { color: #c00; font-weight: bold; } .skipped { color: #666; }
div.wide { overflow-x: auto; }
pre { background: #f7f7f7; padding: .5rem; overflow-x: auto; font-size: .8rem; }
svg.chart { width: 100%; height: auto; max-width: 760px; display: block; margin: .4rem 0; }
@media print { body { max-width: none; margin: 0; } h2 { break-after: avoid; }
               div.wide { overflow: visible; }
               svg.chart, table { break-inside: avoid; } }
"""


def fmt(value: object) -> str:
    """A value for a cell: numbers to 4 significant digits, lists joined, None as —.

    Parameters
    ----------
    value : object

    Returns
    -------
    str
    """
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(fmt(v) for v in value)
    return str(value)


def status_cell(status: str) -> str:
    """A status as a coloured cell's content.

    Parameters
    ----------
    status : {"ok", "warning", "failed", "skipped"}

    Returns
    -------
    str
    """
    return f'<span class="{escape(status)}">{escape(status)}</span>'


def table(headers: Sequence[str], rows: Sequence[Sequence[object]], *,
          raw: Sequence[int] = ()) -> str:
    """An HTML table; numbers right-aligned; the columns in ``raw`` hold HTML already.

    Parameters
    ----------
    headers : sequence of str
    rows : sequence of sequence
    raw : sequence of int, optional

    Returns
    -------
    str
    """
    head = "".join(f"<th>{escape(h)}</th>" for h in headers)
    body = []
    for row in rows:
        cells = []
        for k, v in enumerate(row):
            if k in raw:
                cells.append(f"<td>{v}</td>")
            else:
                num = isinstance(v, (int, float)) and not isinstance(v, bool)
                cells.append(f'<td{" class=num" if num else ""}>{escape(fmt(v))}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    return (f"<div class=wide><table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}"
            f"</tbody></table></div>")


def section(title: str, *parts: str, level: int = 2) -> str:
    """A heading and its parts.

    Parameters
    ----------
    title : str
    *parts : str
        HTML.
    level : int, optional

    Returns
    -------
    str
    """
    return f"<section><h{level}>{escape(title)}</h{level}>{''.join(parts)}</section>"


def page(title: str, body: Sequence[str], generator: str) -> str:
    """The whole document.

    Parameters
    ----------
    title : str
    body : sequence of str
        The sections' HTML.
    generator : str
        What made it (the version), in the page's footer.

    Returns
    -------
    str
    """
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{escape(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{escape(title)}</h1>{''.join(body)}"
            f"<footer><p class=\"skipped\">{escape(generator)}</p></footer></body></html>\n")
