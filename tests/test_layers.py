"""The import floors of the documentation's "Layout" (docs/layout.md): a module imports only from lower floors (or from
its own package). The test reads every module's imports, those inside functions too, so a
lazy import that runs upward fails as well."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "flexsense"

# floor of each top-level module or package of flexsense, lowest first
FLOORS = {
    "errors": 0, "version": 0, "records": 0, "lazy": 0,
    "plant": 1, "dsp": 1,
    "io": 2,
    "excitation": 3, "observers": 3, "ident": 3,
    "control": 4,
    "pipeline": 5, "plots": 5, "report": 5,
    "cli": 6, "__main__": 7,
}


def _imports(source: str, module: tuple[str, ...]) -> list[tuple[int, str]]:
    """(line, top-level flexsense part) of every flexsense import in ``source``, the text
    of the module at ``module`` (its path parts below flexsense/, without ``.py``)."""
    package = list(module[:-1])  # the package the module lives in
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = base + (node.module.split(".") if node.module else [])
                if target:
                    out.append((node.lineno, target[0]))
                else:  # "from .. import x": x is a top-level part
                    out.extend((node.lineno, a.name) for a in node.names)
            elif node.module and node.module.split(".")[0] == "flexsense":
                parts = node.module.split(".")
                out.extend([(node.lineno, parts[1])] if len(parts) > 1 else
                           [(node.lineno, a.name) for a in node.names])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "flexsense" and len(parts) > 1:
                    out.append((node.lineno, parts[1]))
    return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py" or p.parent != PACKAGE)


def test_every_part_has_a_floor():
    parts = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in MODULES}
    assert parts <= set(FLOORS), sorted(parts - set(FLOORS))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_down(path):
    own = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
    upward = [f"line {line}: {own} (floor {FLOORS[own]}) imports {target} (floor "
              f"{FLOORS.get(target, '?')})"
              for line, target in _imports(path.read_text(encoding="utf-8"),
                                           path.relative_to(PACKAGE).with_suffix("").parts)
              if target != own and FLOORS.get(target, 99) >= FLOORS[own]]
    assert not upward, upward


def test_the_reader_resolves_every_import_form():
    """Relative (at any depth, in a function too), absolute and package-level forms."""
    source = ("from ..errors import DataError\n"
              "from . import linear\n"
              "import flexsense.io.log\n"
              "from flexsense import plots\n"
              "def f():\n"
              "    from ...cli import main\n")
    found = _imports(source, ("plant", "sub", "mod"))
    assert found == [(1, "plant"), (2, "plant"), (3, "io"), (4, "plots"), (6, "cli")]


LAYOUT = PACKAGE.parent / "docs" / "layout.md"
BOTTOM = {"errors", "version", "records", "lazy"}


def test_the_layout_page_lists_the_real_imports():
    """docs/layout.md: the part → parts list equals what the modules import."""
    text = LAYOUT.read_text(encoding="utf-8")
    block = text.split("Today's imports, part by part", 1)[1].split("```", 2)[1]
    drawn = {}
    for line in block.strip().splitlines():
        part, deps = (s.strip() for s in line.split("→"))
        drawn[part] = set() if deps == "(nothing)" else {d.strip() for d in deps.split(",")}
    real: dict[str, set[str]] = {}
    for path in MODULES:
        own = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        if own in BOTTOM or own.startswith("__"):
            continue
        found = {t for _, t in _imports(path.read_text(encoding="utf-8"),
                                        path.relative_to(PACKAGE).with_suffix("").parts)}
        real.setdefault(own, set()).update(found - BOTTOM - {own})
    assert drawn == real
