"""Optimal excitation: multisine amplitudes and phases by CasADi + IPOPT.

The design maximises ``log det`` of the Fisher information of the parameters to be
identified, scaled by their nominal values (so every parameter's *relative* precision
counts alike), subject to

- no energy in the resonance bands (harmonics there are simply absent),
- the peak current ``|i(t)| <= i_max``: amplitudes and phases are chosen alternately,
  the phases by L_p-norm crest-factor minimisation (:func:`.signals.lp_crest_phases`,
  also once before the first round), the amplitudes by IPOPT
  under ``RMS <= i_max / crest factor`` (three rounds; the final signal is checked on every
  sample and scaled to the exact peak),
- optional motor speed and position limits through the model's rigid-body response to
  the current (``θ̈ = k_t i / J_tot``), as the conservative bound
  ``Σ_k k_t A_k / (J_tot ω_k) <= v_max`` (and ``/ω_k²`` for the position).

Fisher information (white current-sensor noise σ_i, so torque noise ``σ = k_t σ_i``, and
N samples):

``chain`` — (k, c), the output-error model of :mod:`flexsense.ident.model`
    The sensitivities ``S_k`` of the reflected torque to (k, c) given the motor's measured
    motion (:func:`chain_sensitivities`, from the symbolic model's derivatives). For a
    multisine ``FIM = N/(2σ²) Σ_k A_k² Re(S_kᴴ S_k)``: linear in the squared amplitudes;
    phases matter only for the peak constraint.
``actuator`` — (J_m, B_m, F_c, offset), the regression of :mod:`flexsense.ident.actuator`
    ``FIM = N/σ² · mean_t φ φᵀ`` with ``φ = (θ̈, θ̇, sign θ̇, 1)`` along the designed
    motion ``θ̇ = k_t/(jωJ_m + B_m) i`` per harmonic (viscous friction included; Coulomb
    friction left out of the motion, and the sign smoothed as ``tanh(θ̇/ε)`` for the
    derivatives).

Both the design and a plain Schroeder multisine on the same harmonics and the same peak
are reported, with the predicted standard deviation of every parameter.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from typing import Literal

import casadi as ca
import numpy as np

from ..errors import DesignError
from ..plant.linear import parameter_vector
from ..plant.parameters import Plant, require_chain
from ..plant.simulate import DEFAULT_CURRENT_NOISE
from ..plant.symbolic import SymbolicPlant
from .bands import ResonanceBand, resonance_bands
from .metrics import band_energy_db
from .shaping import ExcitationDesign
from .signals import (
    _min_crest_phases,
    crest_factor,
    harmonics_in_band,
    lp_crest_phases,
    multisine_lines,
    n_samples,
)

__all__ = ["optimal_excitation", "chain_sensitivities"]

Kind = Literal["actuator", "chain"]


def chain_sensitivities(plant: Plant, omega: np.ndarray) -> np.ndarray:
    """Sensitivity of the reflected torque to (k, c) *given the motor's motion*, per unit
    current: ``S = ∂H/∂p · M`` [N·m/A per unit parameter], shape (m, 2), complex.

    The output-error fit conditions on the measured motor acceleration, so the model is
    ``H = τ_ref / a_m`` (the chain alone), driven by ``a_m = M(jω) i`` with
    ``M = a_m / i`` of the whole plant; with ``G = τ_ref / i = H M``,
    ``S = ∂G − G ∂M / M``. ``∂A/∂p`` and ``∂B/∂p`` come from the symbolic model (CasADi AD,
    evaluated once); then ``∂x = (jω − A)⁻¹(∂A x + ∂B)`` with ``x = (jω − A)⁻¹ B``. k and c
    scale the whole chain's profile.

    Parameters
    ----------
    plant : Plant
        With a chain; the sensitivities are per unit multiplier of its stiffness and
        damping profiles.
    omega : ndarray, shape (m,)
        Frequencies [rad/s].

    Returns
    -------
    ndarray, shape (m, 2), complex
        S at each frequency, for the stiffness and the damping scale [N·m/A per unit
        parameter].
    """
    n = plant.n_masses
    chain = require_chain(plant, "a chain design")
    sym = SymbolicPlant(n, chain.gear_ratios)
    p0 = parameter_vector(plant)
    s = ca.SX.sym("s", 2)  # multipliers of the stiffness and damping profiles
    p = ca.vertcat(ca.DM(p0[: 3 + n]), s[0] * ca.DM(p0[3 + n: 3 + 2 * n]),
                   s[1] * ca.DM(p0[3 + 2 * n: 3 + 3 * n]), ca.DM(p0[3 + 3 * n:]))
    a, b = sym.state_space(p)
    b = b[:, 0]
    size = n + 1
    gear = 1.0 / chain.gear_ratios[0]  # τ_ref through spring 1's gear (output_matrix)
    k1, c1 = p[3 + n], p[3 + 2 * n]
    c_row = ca.vertcat(k1 * gear**2, -k1 * gear, ca.SX.zeros(size - 2, 1), c1 * gear**2,
                       -c1 * gear, ca.SX.zeros(size - 2, 1)).T
    f = ca.Function("abc", [s], [a, b, c_row, ca.jacobian(ca.vec(a), s), ca.jacobian(b, s),
                                 ca.jacobian(c_row.T, s)])
    av, bv, cv, da, db, dc = (np.asarray(v) for v in f([1.0, 1.0]))
    nx = av.shape[0]
    bv, cv = bv.ravel(), cv.ravel()
    row = size  # the motor's acceleration is the derivative of state ``size`` (θ̇_m)
    out = np.empty((omega.size, 2), dtype=complex)
    for i, wk in enumerate(omega):
        lhs = 1j * wk * np.eye(nx) - av
        x = np.linalg.solve(lhs, bv)
        g = cv @ x
        m = av[row] @ x + bv[row]
        for q in range(2):
            dA = da[:, q].reshape(nx, nx, order="F")
            dx = np.linalg.solve(lhs, dA @ x + db[:, q])
            dg = dc[:, q] @ x + cv @ dx
            dm = dA[row] @ x + av[row] @ dx + db[row, q]
            out[i, q] = dg - g * dm / m
    return out


def _select(k: np.ndarray, count: int) -> np.ndarray:
    if k.size <= count:
        return k
    idx = np.unique(np.round(np.geomspace(1, k.size, count)).astype(int) - 1)
    return np.asarray(k[idx])


# its options are keyword-only, as scipy's
def optimal_excitation(plant: Plant, kind: Kind, duration: float, fs: float, i_max: float, *,  # noqa: PLR0913
                       band: tuple[float, float] | None = None, n_harmonics: int = 50,
                       current_noise: float = DEFAULT_CURRENT_NOISE, velocity_limit: float | None = None,
                       position_limit: float | None = None, avoid_resonances: bool = True,
                       grid: int = 2000) -> tuple[np.ndarray, ExcitationDesign]:
    """Design a D-optimal multisine (see module notes).

    Parameters
    ----------
    plant : Plant
    kind : {"actuator", "chain"}
        Which experiment the information is for.
    duration, fs : float
        [s], [Hz]; the signal has one period over the duration.
    i_max : float
        Peak current [A], > 0.
    band : (float, float), optional
        Candidate frequencies [rad/s]; default 1 rad/s .. 50 rad/s (actuator), or the
        fundamental .. twice the top resonance (chain).
    n_harmonics : int
        Number of harmonics to place (log-spaced over the admissible ones).
    current_noise : float
        σ_i of the current sensor [A].
    velocity_limit, position_limit : float, optional
        Motor speed [rad/s] and position [rad] limits (rigid-body response).
    avoid_resonances : bool
        Leave out the harmonics inside the resonance bands (plants with a chain).
    grid : int
        Time points per period on which the actuator experiment's information is
        evaluated.

    Returns
    -------
    current : ndarray, shape (N,)
        The designed current [A], peak at most ``i_max``.
    design : ExcitationDesign
        The design's figures, with the predicted standard deviations of its parameters
        and of a plain multisine of the same peak.

    Raises
    ------
    DesignError
        ``i_max <= 0``, no admissible harmonic, infeasible limits, solver failure.
    """
    if not (isinstance(i_max, (int, float)) and math.isfinite(i_max) and i_max > 0):
        raise DesignError(f"i_max: must be a finite number > 0, found {i_max!r}")
    if kind not in ("actuator", "chain"):
        raise DesignError(f"kind: expected 'actuator' or 'chain', found {kind!r}")
    if kind == "chain":  # refused first: a design of the chain needs one
        require_chain(plant, "a chain design", error=DesignError)
    n = n_samples(duration, fs)
    w0 = 2 * math.pi * fs / n
    band, bands, k_all = _admissible(plant, kind, duration, fs, band, avoid_resonances)
    k = _select(k_all, n_harmonics)
    omega = k * w0
    m = k.size
    act = plant.actuator
    jt = plant.total_inertia
    sigma = act.torque_constant * current_noise

    amp = ca.MX.sym("A", m)  # MX: a matrix product is one node, its Jacobian the matrix
    tg = np.arange(grid) * (n / fs) / grid
    arg = np.outer(tg, omega)

    fim_expr, scale, names = _information(plant, kind, omega, n, sigma, arg, i_max)
    d = ca.DM(np.diag(scale))

    gain = act.torque_constant / jt
    speed_row = gain / omega          # rigid-body speed amplitude per ampere of harmonic k
    pos_row = gain / omega**2         # rigid-body position amplitude per ampere

    def crest(a: np.ndarray, phase: np.ndarray) -> float:
        x = multisine_lines(n, fs, n, k, amplitudes=a, phases=phase)
        return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))

    # start: the plain Schroeder multisine at the same peak
    mm = np.arange(1, m + 1)
    plain_ph = -math.pi * mm * (mm - 1) / m
    plain = multisine_lines(n, fs, n, k, amplitudes=np.ones(m), phases=plain_ph)
    plain_amp = np.full(m, i_max / np.max(np.abs(plain)))
    for name, row, limit in (("speed", speed_row, velocity_limit),
                             ("position", pos_row, position_limit)):
        if limit is not None and row @ plain_amp > limit:
            raise DesignError(
                f"the {name} limit {limit:g} is too tight for a multisine at {i_max:g} A in "
                f"{band[0]:g}..{band[1]:g} rad/s (it needs up to {row @ plain_amp:.3g}); "
                f"relax the limit, lower i_max or move the band up")
    t0 = _time.perf_counter()
    # phases first: at the plain amplitudes a low crest factor alone buys RMS under the peak
    a_opt, ph_opt = plain_amp, lp_crest_phases(n, k, plain_amp, plain_ph)
    limits = ((speed_row, velocity_limit), (pos_row, position_limit))
    a_opt, ph_opt = _alternated(lambda a, ph: -ca.log(ca.det(d @ fim_expr(a, ph) @ d)), amp,
                                (a_opt, ph_opt), crest, (n, k), i_max, limits)
    elapsed = _time.perf_counter() - t0
    signal = multisine_lines(n, fs, n, k, amplitudes=a_opt, phases=ph_opt)
    scale_to_peak = i_max / np.max(np.abs(signal))  # exactly i_max, on every sample
    for row, limit in limits:
        if limit is not None:
            scale_to_peak = min(scale_to_peak, limit / float(row @ a_opt))
    a_opt = a_opt * scale_to_peak
    signal = signal * scale_to_peak
    cov_opt = np.linalg.inv(np.asarray(ca.Function("f", [amp], [fim_expr(amp, ph_opt)])(a_opt)))
    cov_plain = np.linalg.inv(np.asarray(ca.Function("f", [amp], [fim_expr(amp, plain_ph)])(plain_amp)))
    std = {nm: float(math.sqrt(cov_opt[i, i])) for i, nm in enumerate(names)}
    std.update({f"plain:{nm}": float(math.sqrt(cov_plain[i, i])) for i, nm in enumerate(names)})
    std["design_time"] = elapsed
    centers = sorted({c for b in bands for c in b.centers})
    design = ExcitationDesign(
        kind="rigid" if (kind == "chain" and bands) else kind, method="optimal",
        duration=float(duration), fs=float(fs), amplitude=float(np.max(np.abs(signal))),
        band=(float(band[0]), float(band[1])), bands=bands, crest_factor=crest_factor(signal),
        resonance_energy_db={c: band_energy_db(signal, fs, c) for c in centers},
        predicted_std=std)
    return signal, design


def _admissible(plant: Plant, kind: Kind, duration: float, fs: float,
                band: tuple[float, float] | None, avoid_resonances: bool
                ) -> tuple[tuple[float, float], tuple[ResonanceBand, ...], np.ndarray]:
    """The design's band (the kind's default where None: 1–50 rad/s for the actuator, up to
    twice the top resonance for the chain), the resonance bands it keeps off, and the
    harmonics of the period within the band and outside them; refused where none is."""
    n = n_samples(duration, fs)
    w0 = 2 * math.pi * fs / n
    bands = resonance_bands(plant) if (plant.chain is not None and avoid_resonances) else ()
    if band is None:
        if kind == "actuator":
            band = (1.0, 50.0)
        else:
            top = max(c for b in resonance_bands(plant) for c in b.centers)
            band = (w0, min(2 * top, 0.8 * math.pi * fs))
    k_all = harmonics_in_band(duration, fs, band)
    for b in bands:
        k_all = k_all[~b.contains(k_all * w0)]
    if k_all.size == 0:
        raise DesignError(
            f"no admissible harmonic: band {band[0]:g}..{band[1]:g} rad/s with spacing "
            f"{w0:.3g} rad/s" + (" outside the resonance bands" if bands else "")
            + "; widen the band or lengthen the duration")
    return band, bands, k_all


Information = Callable[[ca.MX, np.ndarray], "ca.MX | ca.DM"]


def _information(plant: Plant, kind: Kind, omega: np.ndarray, n: int, sigma: float,
                 arg: np.ndarray, i_max: float
                 ) -> tuple[Information, np.ndarray, tuple[str, ...]]:
    """The Fisher information of the design's parameters as a CasADi expression of the
    amplitudes and phases (the chain's k, c from the modes' sensitivities; the actuator's
    J, B, F_c and the offset from the motion a multisine makes on the time grid ``arg``),
    their scales and names."""
    act = plant.actuator
    if kind == "chain":
        chain = require_chain(plant, "a chain design", error=DesignError)
        sens = chain_sensitivities(plant, omega)
        mk = np.real(np.einsum("ki,kj->kij", sens.conj(), sens))  # (m, 2, 2)
        chain_scale = np.array([chain.stiffness[0], chain.damping[0]])

        def chain_fim(a: ca.MX, phase: np.ndarray) -> ca.MX | ca.DM:
            # S is per unit multiplier of the profile (k = s_k k0): divide by k0, c0 for (k, c)
            fim_s = sum(a[i] ** 2 * ca.DM(mk[i]) for i in range(omega.size)) * (n / (2 * sigma**2))
            return fim_s / ca.DM(np.outer(chain_scale, chain_scale))
        return chain_fim, chain_scale, ("stiffness", "damping")
    jm, grid = act.inertia, arg.shape[0]
    scale = np.array([jm, max(act.viscous_friction, 1e-3 * jm * omega.mean()),
                      max(act.coulomb_friction, 1e-3 * act.torque_constant * i_max),
                      max(act.coulomb_friction, 1e-3 * act.torque_constant * i_max)])
    eps = 0.05 * act.torque_constant * i_max / abs(1j * omega.min() * jm + act.viscous_friction)
    # motor speed per ampere of each harmonic, viscous friction included (below
    # B/J the speed is limited by B, not by the inertia)
    h = act.torque_constant / (1j * omega * jm + act.viscous_friction)

    def actuator_fim(a: ca.MX, phase: np.ndarray) -> ca.MX | ca.DM:
        shifted = arg + phase + np.angle(h)
        velm = ca.DM(np.abs(h) * np.cos(shifted)) @ a
        acc = ca.DM(-omega * np.abs(h) * np.sin(shifted)) @ a
        phi = ca.horzcat(acc, velm, ca.tanh(velm / eps), ca.DM.ones(grid))
        information: ca.MX = (phi.T @ phi) * (n / grid / sigma**2)
        return information
    return actuator_fim, scale, ("inertia", "viscous_friction", "coulomb_friction", "offset")


def _alternated(objective_of: Callable[[ca.MX, np.ndarray], ca.MX], amp: ca.MX,
                start: tuple[np.ndarray, np.ndarray],
                crest: Callable[[np.ndarray, np.ndarray], float], lines: tuple[int, np.ndarray],
                i_max: float, limits: tuple[tuple[np.ndarray, float | None], ...]
                ) -> tuple[np.ndarray, np.ndarray]:
    """From the ``start`` amplitudes and phases, three rounds of the amplitudes by IPOPT
    given the phases (the RMS under the peak at the phases' crest factor, the speed and
    position limits as linear constraints), then the phases given the amplitudes (the
    ``lines`` (period's samples, harmonic numbers) they sit on); refused where IPOPT does
    not converge."""
    a_opt, ph_opt = start
    n, k = lines
    m = k.size
    for _ in range(3):
        cf = crest(a_opt, ph_opt)
        g, ub = [ca.sumsqr(amp) / 2], [(i_max / cf) ** 2]
        for row, limit in limits:
            if limit is not None:
                g.append(ca.DM(row).T @ amp)
                ub.append(limit)
        solver = ca.nlpsol("design", "ipopt", {"x": amp, "f": objective_of(amp, ph_opt),
                                               "g": ca.vertcat(*g)}, {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": 200, "ipopt.tol": 1e-9})
        sol = solver(x0=a_opt, lbx=np.full(m, 1e-9 * i_max), ubx=np.full(m, i_max),
                     lbg=-np.inf, ubg=np.array(ub))
        status = solver.stats()["return_status"]
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            raise DesignError(f"the optimal design did not converge (IPOPT: {status}); relax "
                              f"the limits or reduce the number of harmonics")
        a_opt = np.asarray(sol["x"]).ravel()
        ph_opt = _min_crest_phases(n, k, a_opt, ph_opt, 30)
    return a_opt, ph_opt
