"""Shared test helpers: in-process CLI runs and the EMPS data location."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest

from flexsense.cli.main import main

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
