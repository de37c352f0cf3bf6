"""The public API: every name in ``flexsense.__all__`` resolves to its subpackage's object,
and neither ``import flexsense`` nor the command line's ``--help`` loads the heavy
libraries (the start-up figure is ``benchmarks/bench_startup.py``)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

import flexsense

HEAVY = ("casadi", "cvxpy", "scipy", "numpy")


def _modules_loaded_by(code: str) -> list[str]:
    probe = f"import sys\n{code}\nprint(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.strip()
    return [m for m in out.split(",") if m]


def test_import_flexsense_loads_no_heavy_library():
    assert _modules_loaded_by("import flexsense") == []


def test_help_and_version_load_no_heavy_library():
    code = ("from flexsense.cli.main import build_parser\n"
            "p = build_parser()\n"
            "p.format_help()")
    assert _modules_loaded_by(code) == []


def test_a_command_loads_only_when_named():
    code = "from flexsense.cli.main import build_parser\nbuild_parser('validate')"
    assert "cvxpy" not in _modules_loaded_by(code)
    assert "cvxpy" in _modules_loaded_by(
        "from flexsense.cli.main import build_parser\nbuild_parser('identify')")


@pytest.mark.parametrize("name", [n for n in flexsense.__all__ if n != "__version__"])
def test_public_name_is_its_subpackages_object(name):
    module = importlib.import_module(f"flexsense.{flexsense._SUBMODULE_OF[name]}")
    assert getattr(flexsense, name) is getattr(module, name)
    assert name in module.__all__


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        flexsense.nope  # noqa: B018


def test_entry_points_a_user_types_from_memory():
    for name in ("read_log", "load_plant", "identify_actuator", "identify_chain",
                 "estimate_log", "SteadyStateKalman", "rts_smoother", "simulate", "Log"):
        assert name in flexsense.__all__
    assert set(dir(flexsense)) >= set(flexsense.__all__)
