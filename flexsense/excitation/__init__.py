"""Excitation signals and designs (rad/s for every frequency).

:mod:`.signals` multisine (Schroeder or minimum-crest phases), chirp, PRBS;
:mod:`.bands` resonance bands from the symbolic model; :mod:`.shaping` rigid-mode inputs
(Fourier synthesis, band-stop bank, ZV/ZVD/EI shapers); :mod:`.optimal` D-optimal
multisines (CasADi + IPOPT); :mod:`.metrics` band energy and flexible-mode content.
"""

from .bands import ResonanceBand, resonance_bands
from .broadband import broadband_band, broadband_excitation
from .metrics import FlexibleContent, band_energy_db, flexible_content
from .optimal import chain_sensitivities, optimal_excitation
from .shaping import METHODS, ExcitationDesign, rigid_excitation, shaper_impulses
from .signals import chirp, crest_factor, harmonics_in_band, multisine, multisine_lines, n_samples, prbs

__all__ = [
    "broadband_band", "broadband_excitation",
    "ResonanceBand", "resonance_bands", "FlexibleContent", "band_energy_db", "flexible_content",
    "chain_sensitivities", "optimal_excitation", "METHODS", "ExcitationDesign",
    "rigid_excitation", "shaper_impulses", "chirp", "crest_factor", "harmonics_in_band",
    "multisine", "multisine_lines", "n_samples", "prbs",
]
