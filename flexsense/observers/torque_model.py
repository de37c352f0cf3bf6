"""How the external torque is modelled as a random process, for the Kalman filter and
the smoother (:mod:`.kalman`):

- ``random-walk``: ``τ̇ = w``;
- ``integrated-random-walk``: ``τ̈ = w``;
- ``double-integrated-random-walk``: ``τ⃛ = w`` (less lag on smooth torques: the
  causal filter's best generic model at 3–5 rad/s, docs/estimation.md);
- ``harmonic``: ``τ̈ = −ω_τ² τ + w`` (a sinusoid of known frequency, drifting amplitude).

:class:`TorqueSpec` is the choice as the command line and jobs files name it;
:class:`TorqueModel` adds the masses it acts on and the noise intensity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ..errors import ConfigError

__all__ = ["TorqueKind", "TorqueSpec", "TorqueModel", "DEFAULT_INTENSITY", "INTENSITY_UNITS",
           "GENERIC_KINDS", "intensity_for_step"]

TorqueKind = Literal["random-walk", "integrated-random-walk", "double-integrated-random-walk",
                     "harmonic"]
#: The default intensity of each kind (:class:`TorqueModel`), and its unit.
DEFAULT_INTENSITY = {"random-walk": 1e-3, "integrated-random-walk": 0.1,
                     "double-integrated-random-walk": 6.0, "harmonic": 1e-3}
INTENSITY_UNITS = {"random-walk": "N^2 m^2/s", "integrated-random-walk": "N^2 m^2/s^3",
                   "double-integrated-random-walk": "N^2 m^2/s^5", "harmonic": "N^2 m^2/s^3"}
_ORDER = {"random-walk": 1, "integrated-random-walk": 2, "double-integrated-random-walk": 3,
          "harmonic": 2}
#: The kinds that need no frequency (``--torque-model auto`` chooses among them).
GENERIC_KINDS: tuple[TorqueKind, ...] = ("random-walk", "integrated-random-walk",
                                         "double-integrated-random-walk")


def intensity_for_step(kind: TorqueKind, torque: float, dt: float) -> float:
    """The intensity at which the kind's torque, from rest, moves by ``torque`` (one standard
    deviation) within one sample interval: the ``n``-fold integral of white noise of
    intensity ``q`` has variance ``q dtᵃ / (a ((n−1)!)²)`` after ``dt``, with ``a = 2n − 1``
    (the harmonic kind as the integrated random walk: over one sample its frequency does
    not matter).

    Parameters
    ----------
    kind : TorqueKind
    torque : float
        [N·m, or N on a linear axis].
    dt : float
        Sample interval [s].

    Returns
    -------
    float
        In the kind's unit (:data:`INTENSITY_UNITS`).

    Examples
    --------
    >>> from flexsense.observers.torque_model import intensity_for_step
    >>> intensity_for_step("random-walk", 2.0, 0.01), intensity_for_step("integrated-random-walk", 1.0, 0.5)
    (400.0, 24.0)
    """
    n = _ORDER[kind]
    a = 2 * n - 1
    return torque * torque * a * math.factorial(n - 1) ** 2 / dt ** a


@dataclass(frozen=True)
class TorqueSpec:
    """Which random process models the external torque: the ``--torque-model`` option,
    parsed once where it enters (command line, jobs file).

    Parameters
    ----------
    kind : {"random-walk", "integrated-random-walk", "double-integrated-random-walk", "harmonic"}
    frequency : float, optional
        ω_τ [rad/s], > 0 for the harmonic model, 0 otherwise.

    Raises
    ------
    ConfigError
        An unknown kind, or a frequency that does not fit the kind.

    Examples
    --------
    >>> from flexsense.observers import TorqueSpec
    >>> spec = TorqueSpec.parse("harmonic:2.5")
    >>> spec.kind, spec.frequency, str(spec)
    ('harmonic', 2.5, 'harmonic:2.5')
    """

    kind: TorqueKind
    frequency: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in _ORDER:
            raise ConfigError(f"torque_model: unknown kind {self.kind!r}; expected one of "
                              f"{', '.join(_ORDER)}")
        harmonic = self.kind == "harmonic"
        if harmonic != (math.isfinite(self.frequency) and self.frequency > 0):
            raise ConfigError(f"torque_model: {self.kind} needs "
                              + ("a frequency > 0 rad/s" if harmonic else "no frequency")
                              + f", found {self.frequency!r}")

    @classmethod
    def parse(cls, text: str) -> TorqueSpec:
        """``random-walk``, ``integrated-random-walk``, ``double-integrated-random-walk``
        or ``harmonic:FREQ_RAD_S``.

        Parameters
        ----------
        text : str

        Returns
        -------
        TorqueSpec

        Raises
        ------
        ConfigError
            Any other text, naming the forms accepted.
        """
        kind, sep, freq = str(text).partition(":")
        if kind in GENERIC_KINDS and not sep:
            return cls(GENERIC_KINDS[GENERIC_KINDS.index(kind)])  # the kind, typed
        if kind == "harmonic" and sep:
            try:
                w = float(freq)
            except ValueError:
                w = -1.0
            if w > 0 and math.isfinite(w):
                return cls("harmonic", w)
        raise ConfigError(f"torque_model: expected {', '.join(GENERIC_KINDS)} or "
                          f"harmonic:FREQ_RAD_S, found {text!r}")

    def __str__(self) -> str:
        return f"harmonic:{self.frequency!r}" if self.kind == "harmonic" else self.kind


@dataclass(frozen=True)
class TorqueModel:
    """How the external torque is modelled.

    Parameters
    ----------
    masses : tuple of int
        Masses carrying an external torque: 1..n along the chain, 0 the motor itself (a
        rigid axis, or a load on the motor); default the last one (the motor when the
        plant has no chain).
    kind : {"random-walk", "integrated-random-walk", "double-integrated-random-walk", "harmonic"}
    intensity : float, optional
        Spectral intensity of the driving white noise w [N²m²/s for random-walk,
        N²m²/s³ for the integrated and harmonic ones, N²m²/s⁵ for the double integrated];
        by default 1e-3 (random walk, harmonic), 6 (double integrated) or 0.1 (integrated
        random walk), the best of sweeps for torques of some 0.05 N·m at 1–5 rad/s on the
        Table I and 5-mass rigs (CHANGELOG.md has the sweeps). The integrated random walk is the default kind (the
        smoother's best); the double integrated one lags a moving torque less and is the
        causal filter's best generic model (``flexsense estimate --method kalman`` uses
        it by default); when the torque's frequency is known the harmonic model is much
        better still for the causal filter. Tune the intensity to the torques expected.
    frequency : float
        ω_τ of the harmonic model [rad/s].
    """

    masses: tuple[int, ...] = ()
    kind: TorqueKind = "integrated-random-walk"
    intensity: float | None = None
    frequency: float = 0.0

    @property
    def order(self) -> int:
        """Torque states per mass: 1 (random walk), 2 (integrated, harmonic), 3."""
        return _ORDER[self.kind]

    @property
    def noise_intensity(self) -> float:
        """The intensity used: ``intensity``, or the kind's default when it is None."""
        return DEFAULT_INTENSITY[self.kind] if self.intensity is None else float(self.intensity)

    def __post_init__(self) -> None:
        if self.kind not in DEFAULT_INTENSITY:
            raise ConfigError(f"torque model: unknown kind {self.kind!r}; expected one of "
                              f"{', '.join(DEFAULT_INTENSITY)}")
        if self.intensity is not None and not (isinstance(self.intensity, (int, float))
                                               and self.intensity > 0):
            raise ConfigError(f"torque model: intensity must be > 0, found {self.intensity!r}")
        if self.kind == "harmonic" and not self.frequency > 0:
            raise ConfigError("torque model: the harmonic model needs a frequency > 0 rad/s")
