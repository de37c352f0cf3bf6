"""The public API: every name in ``flexsense.__all__`` resolves to its subpackage's object,
and neither ``import flexsense`` nor the command line's ``--help`` loads the heavy
libraries (the start-up figure is ``benchmarks/bench_startup.py``)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

import flexsense
import flexsense.ident
import flexsense.pipeline
from flexsense.lazy import lazy_names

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


SUBPACKAGES = ("errors", "plant", "io", "excitation", "ident", "observers", "dsp", "control",
               "pipeline")
LAZY = (flexsense, flexsense.ident, flexsense.pipeline)


@pytest.mark.parametrize("name", [n for n in flexsense.__all__ if n != "__version__"])
def test_public_name_is_its_subpackages_object(name):
    homes = [m for m in (importlib.import_module(f"flexsense.{p}") for p in SUBPACKAGES)
             if name in m.__all__]
    assert len(homes) == 1 and getattr(flexsense, name) is getattr(homes[0], name)


@pytest.mark.parametrize("package", LAZY, ids=lambda p: p.__name__)
def test_a_lazy_name_is_no_submodule_s_name(package):
    """Importing a submodule binds its name on the package, which would shadow a lazy
    function of the same name."""
    folder = Path(package.__file__).parent
    submodules = {p.stem for p in folder.glob("*.py")} | {p.name for p in folder.iterdir() if p.is_dir()}
    assert set(package.__all__) & submodules == set()
    assert all(getattr(package, n) is not None for n in package.__all__)


def test_lazy_names_refuse_an_all_that_disagrees_with_the_imports(tmp_path):
    init = tmp_path / "__init__.py"
    init.write_text("if TYPE_CHECKING:\n    from .a import x as x\n    from .b import y as y\n")
    with pytest.raises(ImportError, match=r"differ in \['y'\]"):
        lazy_names("pkg", str(init), ["x"])


def test_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        flexsense.nope  # noqa: B018


def test_entry_points_a_user_types_from_memory():
    for name in ("read_log", "load_plant", "identify_actuator", "identify_chain",
                 "estimate_log", "SteadyStateKalman", "rts_smoother", "simulate", "Log"):
        assert name in flexsense.__all__
    assert set(dir(flexsense)) >= set(flexsense.__all__)


# what no command of the estimate/identify path may load: the batch engine, the monitor,
# the excitation design, the torque loop and the optional extras
NOT_RUN = ("flexsense.pipeline.batch", "flexsense.pipeline.jobs", "flexsense.pipeline.monitor",
           "flexsense.excitation", "flexsense.control", "flexsense.plots", "matplotlib", "dask", "tqdm")
_LOGS = {"actuator": ("table1-actuator", "identify", "actuator"), "chain": ("table1", "estimate")}


def _import_times(tmp_path, kind: str) -> dict[str, int]:
    """Self time [us] of every module imported by the command on a 2 s log of ``kind``,
    read from ``python -X importtime`` on its second run (the first writes the bytecode, as
    installing a package does)."""
    plant, *command = _LOGS[kind]
    log = tmp_path / f"{kind}.csv"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    subprocess.run([sys.executable, "-m", "flexsense", "simulate", "--plant", plant, "--signal",
                    "multisine", "--duration", "2", "--fs", "1000", "--out", str(log)], env=env, check=True,
                   capture_output=True)
    run = ["-m", "flexsense", *command, "--plant", plant, str(log),
           "--out", str(tmp_path / ("out.toml" if kind == "actuator" else "out.csv"))]
    subprocess.run([sys.executable, *run], env=env, check=True, capture_output=True)  # the bytecode
    stderr = subprocess.run([sys.executable, "-X", "importtime", *run], env=env, check=True,
                            capture_output=True, text=True).stderr
    times = {}
    for line in stderr.splitlines():
        if line.startswith("import time:") and "self [us]" not in line:
            _, self_us, _, name = (part.strip() for part in line.replace("import time:", "|").split("|"))
            times[name] = int(self_us)
    return times


@pytest.mark.parametrize("kind", sorted(_LOGS))
def test_a_command_imports_only_what_it_runs(tmp_path, kind):
    """``identify actuator`` and ``estimate`` load none of :data:`NOT_RUN` (``estimate``
    not cvxpy either: it solves no least squares), and flexsense's own modules cost at most
    0.12 of what the libraries they use cost to import in the same run (measured 0.05-0.06
    with cached bytecode: the bound fails when flexsense's own share doubles)."""
    times = _import_times(tmp_path, kind)
    not_run = NOT_RUN + (("cvxpy", "flexsense.ident.lsq") if kind == "chain" else ())
    assert [m for m in times if m.startswith(not_run)] == []
    own = sum(t for m, t in times.items() if m.startswith("flexsense"))
    assert own / sum(t for m, t in times.items() if not m.startswith("flexsense")) < 0.12
