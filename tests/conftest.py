"""Shared test helpers: in-process CLI runs and the EMPS data location."""

from __future__ import annotations

import importlib
import os
import sys

# One BLAS thread for the suite and the commands it starts (before numpy is imported): the
# tests run one at a time on small matrices, often beside a batch's worker processes,
# where OpenBLAS's spinning threads cost more than they give. A value the caller set
# stays.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from flexsense.cli.main import main  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
EMPS = SHARED / "data" / "emps"


@dataclass
class CliResult:
    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """Run ``flexsense ARGS`` in-process; returns exit code, stdout and stderr."""

    def run(*argv: str) -> CliResult:
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse usage errors and --help
            code = int(exc.code or 0)
        cap = capsys.readouterr()
        return CliResult(code, cap.out, cap.err)

    return run


@pytest.fixture(scope="session")
def bench():
    """A module of ``benchmarks/`` by name (``bench("rig")``: the verdict corpus's rig),
    imported with its folder on the path, as the benchmarks import each other."""
    def load(name: str):
        sys.path.insert(0, str(REPO / "benchmarks"))
        try:
            return importlib.import_module(name)
        finally:
            sys.path.pop(0)

    return load
