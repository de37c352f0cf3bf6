"""Numerical (numpy/scipy) twin of the symbolic multi-mass model.

Generalised coordinates ``q = (θ_m, θ_1, …, θ_n)``, state ``x = (q, q̇)`` of length
2(n+1), inputs ``u = (i_m, τ_ext,1, …, τ_ext,n)``. Coulomb friction and the constant
offset are not part of the linear model; the simulator adds them as motor torques.

Every function here has a counterpart in :mod:`flexsense.plant.symbolic`; the tests hold
them equal to 1e-10.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.signal

from ..errors import ConfigError
from ..records import Record
from .parameters import Chain, Plant, require_chain

#: The smallest ratio of a mode's squared frequency to the fastest's that :func:`modes`
#: takes: below it the eigenvalue's rounding error (about eps times the largest) passes
#: a hundredth of its value.
RESOLVED_SPREAD = 100 * float(np.finfo(float).eps)

__all__ = [
    "RESOLVED_SPREAD",
    "parameter_names",
    "parameter_vector",
    "mass_damping_stiffness",
    "shaft_torque_row",
    "state_matrices",
    "output_matrix",
    "discretize_state_space",
    "held_response",
    "Modes",
    "modes",
    "QuasiStaticCompliance",
    "quasi_static_compliance",
    "to_scipy",
    "to_control",
]

Boundary = Literal["free", "clamped"]


def parameter_names(n_masses: int) -> tuple[str, ...]:
    """Names of the entries of the parameter vector ``p`` for a chain of ``n_masses``.

    ``p = (J_m, k_t, B_m, J_1..J_n, k_1..k_n, c_1..c_n, g_1..g_n)``, g_i the viscous
    friction of mass i to the frame; the first three use the TOML names ``inertia``,
    ``torque_constant``, ``viscous_friction``.

    Parameters
    ----------
    n_masses : int

    Returns
    -------
    tuple of str, length 3 + 4n
    """
    n = int(n_masses)
    return (
        ("inertia", "torque_constant", "viscous_friction")
        + tuple(f"J_{i}" for i in range(1, n + 1))
        + tuple(f"k_{i}" for i in range(1, n + 1))
        + tuple(f"c_{i}" for i in range(1, n + 1))
        + tuple(f"g_{i}" for i in range(1, n + 1))
    )


def parameter_vector(plant: Plant) -> np.ndarray:
    """The parameter vector ``p`` of ``plant``, shape (3 + 4n,), ordered as :func:`parameter_names`.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    ndarray, shape (3 + 4n,)
    """
    a = plant.actuator
    head = [a.inertia, a.torque_constant, a.viscous_friction]
    if plant.chain is None:
        return np.array(head)
    c = plant.chain
    return np.array(head + list(c.inertias) + list(c.stiffness) + list(c.damping)
                    + list(c.ground_damping))


def _spring_matrix(values: np.ndarray, size: int, ratios: np.ndarray | None = None) -> np.ndarray:
    """Free-free matrix of springs (or dampers) ``values[s]`` joining DOF s and s+1, through
    a gear of ratio ``ratios[s]`` (twist ``q_s / r − q_{s+1}``: the sum of ``v e eᵀ`` with
    ``e = (1/r, −1)``)."""
    out = np.zeros((size, size))
    for s, v in enumerate(values):
        g = 1.0 if ratios is None else 1.0 / float(ratios[s])
        out[s, s] += v * g * g
        out[s + 1, s + 1] += v
        out[s, s + 1] -= v * g
        out[s + 1, s] -= v * g
    return out


def mass_damping_stiffness(plant: Plant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices M, D, K, each shape (n+1, n+1).

    ``M q̈ + D q̇ + K q = e_0 k_t i_m + [0; τ_ext]``; D holds B_m at (0, 0) and the
    masses' viscous friction to the frame g_i on its diagonal.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    M, D, K : ndarray, shape (n+1, n+1)
    """
    size = plant.n_dof
    m = np.diag(plant.inertias)
    if plant.chain is None:
        k = np.zeros((1, 1))
        d = np.zeros((1, 1))
    else:
        gears = np.asarray(plant.chain.gear_ratios)
        k = _spring_matrix(np.asarray(plant.chain.stiffness), size, gears)
        d = _spring_matrix(np.asarray(plant.chain.damping), size, gears)
        d[1:, 1:] += np.diag(plant.chain.ground_damping)
    d[0, 0] += plant.actuator.viscous_friction
    return m, d, k


def state_matrices(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time ``A`` (2N, 2N) and ``B`` (2N, 1+n) with N = n + 1.

    Inputs are ``(i_m [A], τ_ext,1 … τ_ext,n [N·m])``.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    A : ndarray, shape (2N, 2N)
    B : ndarray, shape (2N, 1 + n)
    """
    m, d, k = mass_damping_stiffness(plant)
    size = plant.n_dof
    minv = 1.0 / np.diag(m)
    a = np.zeros((2 * size, 2 * size))
    a[:size, size:] = np.eye(size)
    a[size:, :size] = -minv[:, None] * k
    a[size:, size:] = -minv[:, None] * d
    b = np.zeros((2 * size, size))
    b[size, 0] = plant.actuator.torque_constant / plant.actuator.inertia
    for i in range(1, size):
        b[size + i, i] = minv[i]
    return a, b


def output_matrix(plant: Plant) -> np.ndarray:
    """``C`` (3, 2N): outputs (θ_m [rad], θ̇_m [rad/s], τ_ref [N·m]).

    τ_ref = k_1 (θ_m − θ_1) + c_1 (θ̇_m − θ̇_1) (through a gear r_1: that of the twist
    θ_m/r_1 − θ_1, divided by r_1, in the motor's units); its row is zero for the unloaded
    actuator.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    ndarray, shape (3, 2N)
    """
    size = plant.n_dof
    c = np.zeros((3, 2 * size))
    c[0, 0] = 1.0
    c[1, size] = 1.0
    if plant.chain is not None:  # τ_1 / r_1 with τ_1 = k_1 (θ_m / r_1 − θ_1) + c_1 (…)
        k1, c1, g = plant.chain.stiffness[0], plant.chain.damping[0], 1.0 / plant.chain.gear_ratios[0]
        c[2, [0, 1, size, size + 1]] = [k1 * g * g, -k1 * g, c1 * g * g, -c1 * g]
    return c


def shaft_torque_row(plant: Plant, spring: int) -> np.ndarray:
    """The row of spring i's torque ``k_i (θ_{i−1}/r_i − θ_i) + c_i (θ̇_{i−1}/r_i − θ̇_i)``
    [N·m, in mass i's units] on the state (q, q̇) (spring 1 without a gear: τ_ref).

    Parameters
    ----------
    plant : Plant
    spring : int
        1..n.

    Returns
    -------
    ndarray, shape (2(n+1),)

    Raises
    ------
    ConfigError
        A plant without a chain, or a spring it does not have.
    """
    chain = require_chain(plant, "a shaft torque")
    if not 1 <= spring <= chain.n:
        raise ConfigError(f"spring: expected 1..{chain.n}, found {spring!r}")
    size = plant.n_dof
    row = np.zeros(2 * size)
    k, c = chain.stiffness[spring - 1], chain.damping[spring - 1]
    g = 1.0 / chain.gear_ratios[spring - 1]
    row[[spring - 1, spring, size + spring - 1, size + spring]] = [k * g, -k, c * g, -c]
    return row


def discretize_state_space(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``x[k+1] = Ad x[k] + Bd u[k]``.

    Parameters
    ----------
    a : ndarray, shape (nx, nx)
    b : ndarray, shape (nx, nu)
    dt : float
        Sample interval [s], > 0.

    Returns
    -------
    ad : ndarray, shape (nx, nx)
    bd : ndarray, shape (nx, nu)

    Raises
    ------
    ConfigError
        A sample interval that is not a finite number > 0.

    Notes
    -----
    ``expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]`` (Van Loan): exact for inputs held
    constant over each sample interval.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"dt: must be a finite number > 0, found {dt!r}")
    nx, nu = b.shape
    big = np.zeros((nx + nu, nx + nu))
    big[:nx, :nx] = a
    big[:nx, nx:] = b
    e = scipy.linalg.expm(big * dt)
    return e[:nx, :nx], e[:nx, nx:]


#: Samples per block of :func:`held_response` (its cost per sample grows with it, its
#: Python loop's length falls with it).
RESPONSE_BLOCK = 256


def held_response(ad: np.ndarray, bd: np.ndarray, c: np.ndarray, u: np.ndarray
                  ) -> np.ndarray:
    """The output ``y[k] = c x[k]`` of ``x[k+1] = Ad x[k] + Bd u[k]`` from rest, for one
    input held over each sample (``Ad``, ``Bd`` from :func:`discretize_state_space`).

    Block by block: within a block of :data:`RESPONSE_BLOCK` samples the forced response
    is a Toeplitz product of the Markov parameters ``c Ad^{m−1} Bd`` (every block in one
    product), and only the state at each block's start is carried from block to block:
    the loop runs once per block, not per sample, and no power beyond the block's is
    formed (a rigid-body mode grows, it does not overflow).

    Parameters
    ----------
    ad : ndarray, shape (nx, nx)
    bd : ndarray, shape (nx,) or (nx, 1)
    c : ndarray, shape (nx,)
    u : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N,)
    """
    u = np.asarray(u, dtype=float)
    bd = np.asarray(bd, dtype=float).reshape(-1)
    c = np.asarray(c, dtype=float)
    size = min(RESPONSE_BLOCK, max(u.size, 1))
    powers = [np.eye(ad.shape[0])]  # Ad^0 … Ad^size
    for _ in range(size):
        powers.append(ad @ powers[-1])
    free = np.array([c @ p for p in powers[:size]])          # (size, nx): c Ad^i
    markov = np.concatenate([[0.0], free[:-1] @ bd])         # c Ad^{m−1} Bd, m = 0…size−1
    toeplitz = scipy.linalg.toeplitz(markov, np.zeros(size))  # y_i = Σ_j markov[i−j] u_j
    carry = np.array([powers[size - 1 - j] @ bd for j in range(size)])  # (size, nx)
    padded = np.concatenate([u, np.zeros(-u.size % size)]).reshape(-1, size)
    pushed = padded @ carry  # each block's input's share of the next block's state
    starts = np.empty((padded.shape[0], ad.shape[0]))
    x = np.zeros(ad.shape[0])
    for k, push in enumerate(pushed):
        starts[k] = x
        x = powers[size] @ x + push
    y = padded @ toeplitz.T + starts @ free.T
    return np.asarray(y.reshape(-1)[:u.size])


@dataclass(frozen=True)
class Modes(Record):
    """Undamped flexible modes of a plant.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending (the rigid-body mode of the free plant
        is left out).
    shapes : ndarray, shape (n_dof, n)
        Mass-normalised mode shapes as columns (φᵀ M φ = 1), signed so that the last
        mass moves positively. ``n_dof`` is n + 1 for ``free`` and n for ``clamped``.
    sensitivity : ndarray, shape (n, 3 + 4n)
        ∂ω/∂p with respect to :func:`parameter_vector` [rad/s per unit of p].
    boundary : {"free", "clamped"}
        ``free``: the motor is free (current-driven, the open-loop resonances);
        ``clamped``: the motor is held still (the chain's resonances under a stiff
        position loop, the anti-resonances of the motor-side response).
    """

    omega: np.ndarray
    shapes: np.ndarray
    sensitivity: np.ndarray
    boundary: str


def _check_boundary(plant: Plant, boundary: str) -> Chain:
    if boundary not in ("free", "clamped"):
        raise ConfigError(f"boundary: expected 'free' or 'clamped', found {boundary!r}")
    return require_chain(plant, "the modal analysis")


def modes(plant: Plant, *, boundary: Boundary = "free") -> Modes:
    """Natural frequencies, mode shapes and their parameter sensitivities.

    The sensitivity uses the eigenvalue derivative of the symmetric problem
    ``K φ = λ M φ``: ``∂λ/∂p = φᵀ (∂K/∂p − λ ∂M/∂p) φ`` and ``∂ω/∂p = ∂λ/∂p / (2ω)``.

    Parameters
    ----------
    plant : Plant
        With a chain.
    boundary : {"free", "clamped"}, optional
        The motor free (current-driven, default) or clamped.

    Returns
    -------
    Modes

    Raises
    ------
    ConfigError
        A plant without a chain, an unknown boundary, or modes whose squared frequencies
        span more than a double resolves (:data:`RESOLVED_SPREAD`).
    """
    chain = _check_boundary(plant, boundary)
    m, _, k = mass_damping_stiffness(plant)
    n = plant.n_masses
    first = 0 if boundary == "free" else 1
    mm, kk = m[first:, first:], k[first:, first:]
    lam, phi = scipy.linalg.eigh(kk, mm)
    if boundary == "free":
        lam, phi = lam[1:], phi[:, 1:]
    _check_resolved(lam, boundary)
    phi = phi * np.sign(phi[-1, :])
    omega = np.sqrt(lam)

    names = parameter_names(n)
    sens = np.zeros((n, len(names)))
    size = mm.shape[0]
    for col, name in enumerate(names):
        dm = np.zeros((size, size))
        dk = np.zeros((size, size))
        if name == "inertia" and boundary == "free":
            dm[0, 0] = 1.0
        elif name.startswith("J_"):
            idx = int(name[2:]) - first
            dm[idx, idx] = 1.0
        elif name.startswith("k_"):
            s = int(name[2:])  # spring s joins DOF s-1 and s (free numbering), via its gear
            e = np.zeros(n + 1)
            e[s - 1], e[s] = 1.0 / chain.gear_ratios[s - 1], -1.0
            e = e[first:]
            dk = np.outer(e, e)
        else:
            continue
        dlam = np.einsum("ij,ik,kj->j", phi, dk, phi) - lam * np.einsum(
            "ij,ik,kj->j", phi, dm, phi
        )
        sens[:, col] = dlam / (2.0 * omega)
    return Modes(omega=omega, shapes=phi, sensitivity=sens, boundary=boundary)


def _check_resolved(lam: np.ndarray, boundary: str) -> None:
    """Refuse modes a double cannot resolve: an eigenvalue's rounding error is about
    eps·λ_max, so one below :data:`RESOLVED_SPREAD`·λ_max is known to worse than 1 % (or
    comes out negative, its frequency NaN): the plant's springs or inertias span more
    decades than the modes can be computed over."""
    top = float(np.max(lam, initial=0.0))
    low = float(np.min(lam, initial=top))
    if not (math.isfinite(top) and low > RESOLVED_SPREAD * top):
        raise ConfigError(
            f"chain: the {boundary} modes' squared frequencies span {low:.3g} to {top:.3g} "
            f"(rad/s)^2, a ratio beyond the {1 / RESOLVED_SPREAD:.2g} a double resolves; expected "
            f"springs and inertias whose modes lie within that, e.g. the stiff springs made "
            f"rigid ('flexsense lump')")


@dataclass(frozen=True)
class QuasiStaticCompliance(Record):
    """Compliance between the motor and the chain's centre of inertia under rigid motion.

    When the whole plant accelerates together, spring l carries the torque that
    accelerates the masses behind it, ``S_l θ̈`` with ``S_l = Σ_{j≥l} J_j``. The motor
    then leads the centre-of-inertia angle ``θ_c = Σ J_i θ_i / Σ J_i`` by
    ``θ_m − θ_c = C_k τ_ref`` with ``C_k = Σ_l (S_l/S_1)² / k_l`` (and the same with
    c_l for the velocities). A fit of the paper's eq. 35 with θ̂ = θ_c therefore
    returns ``1/C_k`` and ``1/C_c`` instead of k_1 and c_1 (docs/conventions.md, "What the paper leaves out", 2).

    Attributes
    ----------
    stiffness : float
        C_k [rad/(N·m)].
    damping : float
        C_c [rad·s/(N·m)]; ``inf`` when some damper is zero.
    """

    stiffness: float
    damping: float

    @property
    def equivalent_stiffness(self) -> float:
        """1/C_k [N·m/rad]: what the rigid-mode fit of eq. 35 measures."""
        return 1.0 / self.stiffness

    @property
    def equivalent_damping(self) -> float:
        """1/C_c [N·m·s/rad]: what the rigid-mode fit of eq. 35 measures."""
        return 1.0 / self.damping


def quasi_static_compliance(plant: Plant) -> QuasiStaticCompliance:
    """Centre-of-inertia compliance of ``plant.chain`` (closed form, see the class).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    QuasiStaticCompliance

    Raises
    ------
    ConfigError
        A plant without a chain.
    """
    chain = require_chain(plant, "the chain compliance")
    j = np.asarray(chain.inertias)
    s = np.cumsum(j[::-1])[::-1]
    w = (s / s[0]) ** 2
    k = np.asarray(chain.stiffness)
    c = np.asarray(chain.damping)
    ck = float(np.sum(w / k))
    cc = math.inf if np.any(c == 0.0) else float(np.sum(w / c))
    return QuasiStaticCompliance(stiffness=ck, damping=cc)


def to_scipy(plant: Plant) -> scipy.signal.StateSpace:
    """The plant as a continuous :class:`scipy.signal.StateSpace`.

    Inputs ``(i_m, τ_ext,1..n)``, outputs ``(θ_m, θ̇_m, τ_ref)`` (:func:`output_matrix`),
    state ``(q, q̇)``; Coulomb friction and the offset are not part of the linear model.

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    scipy.signal.StateSpace
    """
    a, b = state_matrices(plant)
    c = output_matrix(plant)
    return scipy.signal.StateSpace(a, b, c, np.zeros((c.shape[0], b.shape[1])))


def to_control(plant: Plant) -> Any:
    """The plant as a python-control ``StateSpace`` (same layout as :func:`to_scipy`).

    Parameters
    ----------
    plant : Plant

    Returns
    -------
    control.StateSpace

    Raises
    ------
    ConfigError
        If python-control is not installed (``pip install control``).
    """
    try:
        import control  # optional dependency: only this export needs it
    except ImportError:
        raise ConfigError("to_control: python-control is not installed (pip install control)") from None
    ss = to_scipy(plant)
    return control.ss(ss.A, ss.B, ss.C, ss.D, inputs=["current"] + [
        f"tau_ext_{i}" for i in range(1, plant.n_dof)], outputs=["theta_m", "omega_m", "tau_ref"])
