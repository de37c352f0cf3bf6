"""The chain anchored to a measured motion, in twist coordinates, as a CasADi function: the
simulated outputs of :mod:`.model`'s output-error fit and their derivatives.

``δ_i = θ_i − θ_a/R_i`` (θ_a the anchor: the motor, or the first chain mass with an
encoder; R_i the product of the gear ratios from the anchor to mass i)::

    J_i (δ̈_i + θ̈_a/R_i) = τ_i − τ_{i+1}/r_{i+1} − g_i (δ̇_i + θ̇_a/R_i) + u_i
    τ_i = k_i (δ_{i−1}/r_i − δ_i) + c_i (δ̇_{i−1}/r_i − δ̇_i),   δ_0 = 0

with ``g_i`` the viscous friction of mass i to the frame and ``u_i`` the known torques on it.
One classical Runge–Kutta step per sample, or more where the chain's fastest mode needs
them (``ω_max h ≤ 1``), the inputs between samples interpolated to fourth order like the
integrator (a linear interpolation biases k where the log has energy near ω·dt ≈ 0.5;
CHANGELOG.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..plant.parameters import Chain

__all__ = ["Family", "Layout", "FAMILIES", "family_values", "chain_outputs", "chain_matrices",
           "interpolated",
           "cubic_rows", "midpoints", "substeps_for", "fastest_mode"]

#: The chain's parameter families, in the order of the fit's unknowns.
FAMILIES = ("stiffness", "damping", "ground_damping", "inertias")
#: Runge–Kutta sub-steps: at most this ω_max·h per sub-step.
MAX_OMEGA_H = 1.0


@dataclass(frozen=True)
class Family:
    """One kind of chain parameter in the fit: its values, ``base @ exp(q)`` when free.

    Attributes
    ----------
    name : str
        One of :data:`FAMILIES`.
    values : ndarray, shape (n,)
        The known (or starting) values.
    base : ndarray of shape (n, nq), or None
        The free directions (None: known): the elements a direction moves are
        ``base @ exp(q)``, the others keep ``values``.
    """

    name: str
    values: np.ndarray
    base: np.ndarray | None

    @property
    def size(self) -> int:
        """Free log-scales nq (0 when known)."""
        return 0 if self.base is None else self.base.shape[1]


def family_values(families: Sequence[Family], q: ca.SX) -> dict[str, ca.SX]:
    """Each family's values as CasADi expressions of the log-scales ``q`` (in
    ``families``' order): ``base @ exp(q)`` on the elements a free family moves, its known
    values elsewhere.

    Parameters
    ----------
    families : sequence of Family
    q : casadi.SX, shape (nq, 1)

    Returns
    -------
    dict of str to casadi.SX
        By family name, each shape (n, 1).
    """
    values: dict[str, ca.SX] = {}
    at = 0
    for f in families:
        if f.base is None:
            values[f.name] = ca.SX(ca.DM(f.values))
        else:
            fixed = np.where(np.any(f.base != 0, axis=1), 0.0, f.values)
            values[f.name] = ca.DM(fixed) + ca.DM(f.base) @ ca.exp(q[at:at + f.size])
            at += f.size
    return values


@dataclass(frozen=True)
class Layout:
    """What the anchored chain takes in and gives out (:func:`chain_outputs`).

    Attributes
    ----------
    reflected : bool
        The reflected torque as the first output.
    positions, shafts, torques : tuple of int
        Chain masses with an encoder, springs with a transducer, masses with a known
        torque (1-based, along the chain).
    ground : bool
        The masses have friction to the frame (the anchor's velocity is an input).
    substeps : int
        Runge–Kutta steps per sample.
    """

    reflected: bool = True
    positions: tuple[int, ...] = ()
    shafts: tuple[int, ...] = ()
    torques: tuple[int, ...] = ()
    ground: bool = False
    substeps: int = 1


def _step(chain: Chain, dt: float, families: Sequence[Family], layout: Layout
          ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """One sample of the anchored chain as CasADi expressions: the symbols ``x`` (state),
    ``u`` (the inputs at the sample's instants) and ``q`` (log-scales), the next state and
    the outputs at ``x`` (both linear in ``x`` and ``u``)."""
    ground, torques, substeps = layout.ground, layout.torques, layout.substeps
    n = chain.n
    ratios = np.asarray(chain.gear_ratios)
    inv_reach = 1.0 / np.cumprod(ratios)  # 1 / R_i (all 1 without gears)
    q = ca.SX.sym("q", sum(f.size for f in families))
    values = family_values(families, q)
    k, c, g, j = (values[name] for name in FAMILIES)
    x = ca.SX.sym("x", 2 * n)
    n_in = 1 + ground + len(torques)
    width = 2 * substeps + 1
    u = ca.SX.sym("u", n_in * width)
    g_prev = ca.DM(1.0 / ratios)

    def spring_torques(xx: ca.SX) -> ca.SX:
        d, v = xx[:n], xx[n:]
        d_prev = ca.vertcat(0, *[d[i] for i in range(n - 1)])
        v_prev = ca.vertcat(0, *[v[i] for i in range(n - 1)])
        return k * (d_prev * g_prev - d) + c * (v_prev * g_prev - v)

    def rhs(xx: ca.SX, instant: int) -> ca.SX:
        inp = [u[s * width + instant] for s in range(n_in)]
        tau = spring_torques(xx)
        tau_next = ca.vertcat(*[tau[i] / ratios[i] for i in range(1, n)], 0)
        force = tau - tau_next
        if ground:
            force = force - g * (xx[n:] + inp[1] * ca.DM(inv_reach))
        for slot, mass in enumerate(torques):
            e = np.zeros(n)
            e[mass - 1] = 1.0
            force = force + ca.DM(e) * inp[1 + ground + slot]
        return ca.vertcat(xx[n:], force / j - inp[0] * ca.DM(inv_reach))

    h = dt / substeps
    xs = x
    for i in range(substeps):
        k1 = rhs(xs, 2 * i)
        k2 = rhs(xs + h / 2 * k1, 2 * i + 1)
        k3 = rhs(xs + h / 2 * k2, 2 * i + 1)
        k4 = rhs(xs + h * k3, 2 * i + 2)
        xs = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    tau_x = spring_torques(x)
    out = ca.vertcat(*([tau_x[0] / ratios[0]] if layout.reflected else []),
                     *[x[m - 1] for m in layout.positions],
                     *[tau_x[s - 1] for s in layout.shafts])
    return x, u, q, xs, out


def chain_outputs(chain: Chain, dt: float, n_samples: int, families: Sequence[Family],
                  layout: Layout = Layout(), *, jacobian: bool = True) -> ca.Function:
    """CasADi function ``(q, x0, u) -> (y (n_out, N), ∂vec(yᵀ)/∂[q; x0])`` (or ``y``
    alone, without ``jacobian``: a simulation at a fraction of the cost).

    ``q`` holds the free families' log-scales in ``families``' order. ``u`` has one column
    per sample: each input (the anchor's acceleration, then — with the layout's ``ground``
    — its velocity, then the known torque on each mass of its ``torques``) at the
    ``2 substeps + 1`` instants ``t_k + j dt / (2 substeps)``. The outputs, at the samples:
    the torque the chain reflects onto its anchor (``reflected``), the twist of each mass
    of ``positions`` and the torque of each spring of ``shafts`` (1-based, along
    ``chain``).

    Parameters
    ----------
    chain : Chain
        Gears, and the known values of every family not free.
    dt : float
        Sample interval [s].
    n_samples : int
        N, the samples simulated.
    families : sequence of Family
        ``stiffness``, ``damping``, ``ground_damping``, ``inertias``, in this order.
    layout : Layout, optional
        Its inputs and outputs (default: the reflected torque alone, one step per sample).
    jacobian : bool, optional
        Also the Jacobian (default).

    Returns
    -------
    casadi.Function
    """
    x, u, q, xs, out = _step(chain, dt, families, layout)
    n = chain.n
    step = ca.Function("step", [x, u, q], [xs, out])
    sim = step.mapaccum("sim", n_samples, [0], [0])
    qm = ca.MX.sym("q", q.shape[0])
    x0 = ca.MX.sym("x0", 2 * n)
    um = ca.MX.sym("u", u.shape[0], n_samples)
    _, y = sim(x0, um, ca.repmat(qm, 1, n_samples))
    z = ca.vertcat(qm, x0)
    if not jacobian:
        return ca.Function("chain_outputs", [qm, x0, um], [y], ["q", "x0", "u"], ["y"])
    return ca.Function("chain_outputs", [qm, x0, um], [y, ca.jacobian(ca.vec(y.T), z)],
                       ["q", "x0", "u"], ["y", "jac"])


def chain_matrices(chain: Chain, dt: float, families: Sequence[Family],
                   layout: Layout = Layout()) -> ca.Function:
    """The sample of :func:`chain_outputs` as matrices: CasADi function ``q -> (Φ, G, C,
    dΦ, dG, dC)`` with ``x[k+1] = Φ x[k] + G u[k]``, ``y[k] = C x[k]`` (the step is linear
    in the state and the inputs) and each matrix's derivative in the log-scales, stacked
    along the rows per scale (``dΦ`` is ``(nq 2n, 2n)``: rows ``i 2n … (i+1) 2n`` are
    ``∂Φ/∂q_i``). Independent of the log's length: built once per structure.

    Parameters
    ----------
    chain, dt, families, layout
        As :func:`chain_outputs`.

    Returns
    -------
    casadi.Function
    """
    x, u, q, xs, out = _step(chain, dt, families, layout)
    mats = [ca.jacobian(xs, x), ca.jacobian(xs, u), ca.jacobian(out, x)]
    nq = q.shape[0]

    def along_q(m: ca.SX) -> ca.SX:
        """∂m/∂q_i for each i, stacked along the rows."""
        return ca.vertcat(ca.SX(0, m.shape[1]), *[
            ca.reshape(ca.jacobian(ca.vec(m), q[i]), m.shape[0], m.shape[1]) for i in range(nq)])

    # the step is linear in x and u: these Jacobians hold q alone
    return ca.Function("chain_matrices", [q], mats + [along_q(m) for m in mats],
                       ["q"], ["phi", "g", "c", "d_phi", "d_g", "d_c"])


def interpolated(x: np.ndarray, substeps: int) -> np.ndarray:
    """A signal between its samples, by the cubic through samples k−1..k+2 (the ends
    extended linearly).

    Parameters
    ----------
    x : ndarray, shape (N + 1,) or (N + 1, k)
    substeps : int
        Runge–Kutta steps per sample.

    Returns
    -------
    ndarray, shape (2 substeps + 1, N) or (2 substeps + 1, N, k)
        Row j: ``x`` at ``t_k + j dt / (2 substeps)``, k = 0..N−1.
    """
    return cubic_rows(np.concatenate([2 * x[:1] - x[1:2], x, 2 * x[-1:] - x[-2:-1]]), substeps)


def cubic_rows(p: np.ndarray, substeps: int) -> np.ndarray:
    """:func:`interpolated` of samples already extended by one on each side: ``p`` holds
    samples k−1 … N+1 (a chunk of a long signal, its neighbours included).

    Parameters
    ----------
    p : ndarray, shape (N + 3,) or (N + 3, k)
    substeps : int

    Returns
    -------
    ndarray, shape (2 substeps + 1, N) or (2 substeps + 1, N, k)
    """
    rows = []
    for jj in range(2 * substeps + 1):
        f = jj / (2 * substeps)
        w = (-f * (f - 1) * (f - 2) / 6, (f + 1) * (f - 1) * (f - 2) / 2,
             -(f + 1) * f * (f - 2) / 2, (f + 1) * f * (f - 1) / 6)
        rows.append(w[0] * p[:-3] + w[1] * p[1:-2] + w[2] * p[2:-1] + w[3] * p[3:])
    return np.array(rows)


def midpoints(a: np.ndarray) -> np.ndarray:
    """Values half way between samples, 4th-order (cubic) interpolation, shape (N−1,).

    Parameters
    ----------
    a : ndarray, shape (N,)

    Returns
    -------
    ndarray, shape (N−1,)
    """
    return np.asarray(interpolated(np.asarray(a, dtype=float), 1)[1])


def fastest_mode(chain: Chain) -> float:
    """The anchored chain's fastest natural frequency [rad/s] (clamped at its anchor).

    Parameters
    ----------
    chain : Chain
        The chain downstream of its anchor.

    Returns
    -------
    float
    """
    n = chain.n
    r = np.asarray(chain.gear_ratios)
    stiff = np.zeros((n, n))
    for i, ki in enumerate(chain.stiffness):  # spring i+1: twist θ_{i}/r − θ_{i+1}
        stiff[i, i] += ki
        if i > 0:
            stiff[i - 1, i - 1] += ki / r[i] ** 2
            stiff[i - 1, i] -= ki / r[i]
            stiff[i, i - 1] -= ki / r[i]
    scale = 1.0 / np.sqrt(np.asarray(chain.inertias))
    return math.sqrt(max(float(np.linalg.eigvalsh(scale[:, None] * stiff * scale).max()), 0))


def substeps_for(chain: Chain, dt: float) -> int:
    """Runge–Kutta steps per sample for the anchored chain: ``ω_max h ≤ 1``.

    Parameters
    ----------
    chain : Chain
        The chain downstream of its anchor (clamped there).
    dt : float
        Sample interval [s].

    Returns
    -------
    int
    """
    return max(1, math.ceil(fastest_mode(chain) * dt / MAX_OMEGA_H))
