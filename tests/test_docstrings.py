"""numpydoc on the public API, checked as python-control checks its own: every public
function, class and public method of the modules' ``__all__`` has a docstring; it documents
every parameter of its signature (and no other) under "Parameters", has "Returns" when it
returns something, "Raises" when its body raises, and the main entry points carry
"Examples"."""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

import flexsense

SECTION = re.compile(r"^(Parameters|Returns|Yields|Raises|Attributes|Examples|Notes|See Also|"
                     r"References|Warns|Other Parameters)\n-{3,}$", re.M)
ENTRY_POINTS = ("read_log", "load_plant", "identify_actuator", "identify_chain",
                "identify_chain_model", "estimate_log", "simulate", "SteadyStateKalman",
                "rts_smoother", "paper_offline", "Log", "Chain", "broadband_excitation")


def _sections(doc: str) -> dict[str, str]:
    doc = inspect.cleandoc(doc)
    marks = list(SECTION.finditer(doc))
    return {m.group(1): doc[m.end(): marks[i + 1].start() if i + 1 < len(marks) else None]
            for i, m in enumerate(marks)}


def _documented(section: str) -> set[str]:
    names: set[str] = set()
    for line in section.splitlines():
        if line and not line.startswith(" "):
            head = line.split(" : ")[0].strip()
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _raises(obj) -> bool:
    try:
        src = textwrap.dedent(inspect.getsource(obj))
    except (OSError, TypeError):
        return False
    tree = ast.parse(src)
    body = tree.body[0]
    # raise statements of this function itself (not of functions defined inside it)
    todo, found = list(ast.iter_child_nodes(body)), False
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, ast.Raise) and node.exc is not None:
            found = True
        todo.extend(ast.iter_child_nodes(node))
    return found


def _problems(name: str, obj, *, is_method: bool = False) -> list[str]:
    doc = inspect.getdoc(obj) if not is_method else obj.__doc__
    if not doc:
        return [f"{name}: no docstring"]
    secs = _sections(doc)
    out = []
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return out
    params = [p for p in sig.parameters if p not in ("self", "cls")
              and sig.parameters[p].kind not in (inspect.Parameter.VAR_POSITIONAL,
                                                  inspect.Parameter.VAR_KEYWORD)]
    every = [p for p in sig.parameters if p not in ("self", "cls")]  # *args may be listed
    if inspect.isclass(obj) and target is object.__init__:
        params = every = []
    # a record's fields may be documented as Attributes (numpydoc's form for dataclasses)
    listed = [s for s in (("Parameters", "Attributes") if inspect.isclass(obj) else
                          ("Parameters",)) if s in secs]
    if params:
        if not listed:
            out.append(f"{name}: no Parameters section for {', '.join(params)}")
        else:
            got = set().union(*(_documented(secs[s]) for s in listed))
            if set(params) - got:
                out.append(f"{name}: parameters not documented: {sorted(set(params) - got)}")
            if got - set(every) and "Attributes" not in listed:
                out.append(f"{name}: documented but not parameters: {sorted(got - set(every))}")
    if not inspect.isclass(obj):
        ret = sig.return_annotation
        if ret not in (inspect.Signature.empty, None, "None") and not name.endswith(".__init__"):
            if "Returns" not in secs and "Yields" not in secs:
                out.append(f"{name}: no Returns section")
    if _raises(target) and "Raises" not in secs and not (inspect.isclass(obj)
                                                         and target is object.__init__):
        out.append(f"{name}: raises but has no Raises section")
    return out


def _public():
    for info in pkgutil.walk_packages(flexsense.__path__, "flexsense."):
        if ".cli" in info.name or info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if getattr(obj, "__module__", None) != module.__name__:
                continue  # re-exported: checked where it is defined
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{module.__name__}.{attr}", obj


OBJECTS = dict(_public())


def _all_problems():
    out = []
    for name, obj in OBJECTS.items():
        out.extend(_problems(name, obj))
        if inspect.isclass(obj):
            for meth, fn in vars(obj).items():
                if meth.startswith("_") or not inspect.isfunction(fn):
                    continue
                out.extend(_problems(f"{name}.{meth}", fn, is_method=True))
    return out


def test_the_walk_finds_the_public_api():
    assert len(OBJECTS) > 100


def test_every_public_name_is_in_its_module_s_all():
    """A function or class without a leading underscore is public, so it is listed (and
    then checked above): the numpydoc check cannot be dodged by leaving a name out."""
    unlisted = []
    for info in pkgutil.walk_packages(flexsense.__path__, "flexsense."):
        if ".cli" in info.name or info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        listed = set(getattr(module, "__all__", ()))
        for name, obj in vars(module).items():
            if (not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
                    and obj.__module__ == module.__name__ and name not in listed):
                unlisted.append(f"{info.name}.{name}")
    assert unlisted == []


def test_every_public_object_has_numpydoc_sections():
    problems = _all_problems()
    assert problems == [], f"{len(problems)} problems:\n" + "\n".join(problems)


@pytest.mark.parametrize("name", ENTRY_POINTS)
def test_main_entry_points_have_examples(name):
    assert "Examples" in _sections(inspect.getdoc(getattr(flexsense, name)) or "")


def test_the_checker_sees_a_missing_parameter():
    def f(a: int, b: int) -> int:
        """Add.

        Parameters
        ----------
        a : int

        Returns
        -------
        int
        """
        return a + b

    assert _problems("f", f) == ["f: parameters not documented: ['b']"]


MODULES_WITH_EXAMPLES = sorted({obj.__module__ for obj in OBJECTS.values()
                                if "Examples" in _sections(inspect.getdoc(obj) or "")}
                               | {"flexsense.records", "flexsense.io.log"})


@pytest.mark.parametrize("module", MODULES_WITH_EXAMPLES)
def test_examples_run(module):
    """Every Examples section is a doctest that passes."""
    import doctest

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result
