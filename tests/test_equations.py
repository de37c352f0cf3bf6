"""The documentation's "Paper equations → code" table (docs/equations.md) against the docstrings: every row's object
(or its module) cites the equation by its own number, as "eq. N"."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

TABLE = Path(__file__).resolve().parent.parent / "docs" / "equations.md"
ROW = re.compile(r"^\| (\d+) \| [^|]+ \| (.+) \|$")


def _rows() -> list[tuple[int, str]]:
    section = TABLE.read_text(encoding="utf-8")
    out = []
    for line in section.splitlines():
        m = ROW.match(line)
        if m:
            out.extend((int(m.group(1)), name) for name in re.findall(r"`([\w.]+)`", m.group(2)))
    return out


def _resolve(dotted: str) -> object:
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


ROWS = _rows()


def test_the_table_lists_the_paper_s_chain():
    eqs = {eq for eq, _ in ROWS}
    assert {14, 20, 21, 27, 28, 30, 33, 35, 38, 39, 40, 41, 42, 47, 48, 49} <= eqs


@pytest.mark.parametrize(("eq", "dotted"), ROWS, ids=[f"eq{e}-{d.rsplit('.', 1)[-1]}"
                                                      for e, d in ROWS])
def test_row_is_cited_where_it_is_implemented(eq, dotted):
    obj = _resolve(dotted)
    texts = [inspect.getdoc(obj) or ""]
    if not inspect.ismodule(obj):
        texts.append(inspect.getdoc(inspect.getmodule(obj)) or "")
    pattern = re.compile(rf"\beq\. {eq}\b", re.IGNORECASE)
    assert any(pattern.search(t) for t in texts), f"eq. {eq} is not cited in {dotted}"
