"""The package version (one place; ``flexsense --version`` and batch results read it)."""

__version__ = "0.1.0"
