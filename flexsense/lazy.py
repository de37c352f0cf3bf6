"""A package's public names imported on first use (PEP 562), as scipy does.

A command imports only the modules it uses: ``flexsense estimate`` never loads cvxpy, the
batch engine or CasADi's optimisers, and ``--help`` loads none of them. A lazy package
writes its public names twice, both checked here at import: as imports under
``typing.TYPE_CHECKING`` (which type checkers and the documentation read, and which say
where each name lives: :func:`lazy_names` reads them from the package's source, as
``lazy_loader.attach_stub`` reads a stub) and as a literal ``__all__``.

A lazy name must not be a submodule's name: importing the submodule binds that name on
the package to the module, which would then shadow the function.
"""

from __future__ import annotations

import ast
import importlib
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["lazy_names"]


def _typing_imports(path: Path) -> dict[str, str]:
    """Each name imported under ``if TYPE_CHECKING:`` in ``path``, to its module (relative,
    with its leading dots)."""
    home: dict[str, str] = {}
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom):
                    home.update({a.asname or a.name: "." * imp.level + (imp.module or "")
                                 for a in imp.names})
    return home


def lazy_names(package: str, init_file: str, public: Sequence[str]
               ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for the package ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    init_file : str
        The package's ``__file__``, whose ``TYPE_CHECKING`` imports say where each public
        name lives.
    public : sequence of str
        The package's ``__all__``.

    Returns
    -------
    getattr_ : callable
        Imports a public name's module on first use and binds the name on the package.
    dir_ : callable
        The package's bound names and its public ones.

    Raises
    ------
    ImportError
        If ``public`` and the ``TYPE_CHECKING`` imports do not name the same names.
    """
    home = _typing_imports(Path(init_file))
    if set(home) != set(public):
        raise ImportError(f"{package}: __all__ and the TYPE_CHECKING imports differ in "
                          f"{sorted(set(home) ^ set(public))}")

    def getattr_(name: str) -> Any:
        try:
            module = home[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)
        return value

    def dir_() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(home))

    return getattr_, dir_
