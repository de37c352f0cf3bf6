"""Excitation signals and designs (rad/s for every frequency)."""

from .signals import chirp, harmonics_in_band, multisine, n_samples, prbs

__all__ = ["chirp", "harmonics_in_band", "multisine", "n_samples", "prbs"]
