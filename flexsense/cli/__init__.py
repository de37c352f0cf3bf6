"""The ``flexsense`` command line (argparse front end; no numerics here)."""

from .main import main

__all__ = ["main"]
