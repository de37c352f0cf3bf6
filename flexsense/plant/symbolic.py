"""Symbolic multi-mass model in CasADi: the only modelling code that imports casadi.

:class:`SymbolicPlant` holds, for a chain of n masses, ``casadi.Function`` objects of the
parameter vector ``p = (J_m, k_t, B_m, J_1..J_n, k_1..k_n, c_1..c_n, g_1..g_n)`` (see
:func:`flexsense.plant.linear.parameter_names`):

- ``matrices(p) -> (M, D, K)`` and ``state_space(p) -> (A, B)`` with inputs
  ``(i_m, τ_ext,1..n)``, the same layout as :mod:`flexsense.plant.linear`;
- ``compliance(p) -> (C_k, C_c)``: the quasi-static compliance between the motor and the
  chain's centre of inertia, derived from the clamped-chain matrices as
  ``C_k = Jᵀ K_cc⁻¹ J / (Σ J)²`` (the numpy twin uses the closed-form sum instead);
- :meth:`SymbolicPlant.modes`: natural frequencies and mode shapes from a Newton
  root-finder on ``(K − λM)φ = 0, φᵀMφ = 1``, whose parameter sensitivities CasADi gets by
  algorithmic differentiation through the implicit-function theorem.

:func:`sampled_loop` builds the one-sample recursion of the sampled-data rig (motor PD
loop, current saturation, encoder quantization, Coulomb friction) as a CasADi function
mapped over a block of samples, which is how the simulator avoids a Python loop;
:class:`BlockRunner` calls it through CasADi's copy-free buffer interface, compiled to
machine code by CasADi's JIT (the system's C compiler) for a long simulation.
"""

from __future__ import annotations

import os
import tempfile
import threading
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError
from .linear import Boundary, Modes, parameter_names

__all__ = ["SymbolicPlant", "LoopLaw", "sampled_loop", "BlockRunner"]


def _spring_matrix(values: ca.SX, size: int, ratios: tuple[float, ...] | None = None) -> ca.SX:
    """As :func:`flexsense.plant.linear._spring_matrix`, gears (constants) included."""
    out = ca.SX.zeros(size, size)
    for s in range(values.shape[0]):
        v = values[s]
        g = 1.0 if ratios is None else 1.0 / float(ratios[s])
        out[s, s] += v * g * g
        out[s + 1, s + 1] += v
        out[s, s + 1] -= v * g
        out[s + 1, s] -= v * g
    return out


class SymbolicPlant:
    """CasADi model of an actuator driving a chain of ``n_masses`` lumped masses.

    Parameters
    ----------
    n_masses : int
        Number of chain masses n >= 1.
    gear_ratios : tuple of float, optional
        The chain's gears (:attr:`flexsense.plant.Chain.gear_ratios`; default none). The
        compliance function assumes none.

    Raises
    ------
    ConfigError
        ``n_masses`` not an integer >= 1.
    """

    def __init__(self, n_masses: int, gear_ratios: tuple[float, ...] | None = None) -> None:
        if isinstance(n_masses, bool) or not isinstance(n_masses, int) or n_masses < 1:
            raise ConfigError(f"n_masses: must be an integer >= 1, found {n_masses!r}")
        n = n_masses
        if gear_ratios is not None and len(gear_ratios) != n:
            raise ConfigError(f"gear_ratios: expected {n} ratios, found {len(gear_ratios)}")
        self.gear_ratios = gear_ratios
        self.n_masses = n
        self.names = parameter_names(n)
        p = ca.SX.sym("p", len(self.names))
        self.p = p
        jm, kt, bm = p[0], p[1], p[2]
        j, k, c = p[3 : 3 + n], p[3 + n : 3 + 2 * n], p[3 + 2 * n : 3 + 3 * n]
        g = p[3 + 3 * n : 3 + 4 * n]  # viscous friction of each mass to the frame
        size = n + 1
        m_diag = ca.vertcat(jm, j)
        m = ca.diag(m_diag)
        kk = _spring_matrix(k, size, gear_ratios)
        dd = _spring_matrix(c, size, gear_ratios) + ca.diag(ca.vertcat(bm, g))
        minv = ca.diag(1.0 / m_diag)
        a = ca.blockcat(
            [[ca.SX.zeros(size, size), ca.SX.eye(size)], [-minv @ kk, -minv @ dd]]
        )
        b_in = ca.SX.zeros(size, size)
        b_in[0, 0] = kt
        for i in range(1, size):
            b_in[i, i] = 1.0
        b = ca.vertcat(ca.SX.zeros(size, size), minv @ b_in)
        self._m, self._k = m, kk
        self.matrices = ca.Function("matrices", [p], [m, dd, kk], ["p"], ["M", "D", "K"])
        self.state_space = ca.Function("state_space", [p], [a, b], ["p"], ["A", "B"])

        s1 = ca.sum1(j)
        ck = ca.mtimes(j.T, ca.solve(kk[1:, 1:], j)) / s1**2
        cc = ca.mtimes(j.T, ca.solve(_spring_matrix(c, size)[1:, 1:], j)) / s1**2
        self.compliance = ca.Function("compliance", [p], [ck, cc], ["p"], ["C_k", "C_c"])

    # ------------------------------------------------------------------ modes
    def _mode_function(self, boundary: Boundary) -> ca.Function:
        first = 0 if boundary == "free" else 1
        size = self.n_masses + 1 - first
        mm = self._m[first:, first:]
        kk = self._k[first:, first:]
        n_modes = self.n_masses
        z = ca.SX.sym("z", n_modes * (size + 1))
        res = []
        for q in range(n_modes):
            blk = z[q * (size + 1) : (q + 1) * (size + 1)]
            lam, phi = blk[0], blk[1:]
            res.append((kk - lam * mm) @ phi)
            res.append(ca.mtimes(phi.T, mm @ phi) - 1.0)
        g = ca.Function("mode_residual", [z, self.p], [ca.vertcat(*res)])
        solver = ca.rootfinder(
            "mode_solver", "newton", g, {"abstol": 1e-9, "abstolStep": 1e-13, "max_iter": 60, "error_on_fail": True}
        )
        z0 = ca.MX.sym("z0", z.shape[0])
        pm = ca.MX.sym("p", self.p.shape[0])
        zs = solver(z0, pm)
        eig = ca.vertcat(*[zs[q * (size + 1)] for q in range(n_modes)])
        shapes = ca.horzcat(
            *[zs[q * (size + 1) + 1 : (q + 1) * (size + 1)] for q in range(n_modes)]
        )
        omega = ca.sqrt(eig)
        return ca.Function(
            f"modes_{boundary}",
            [z0, pm],
            [omega, shapes, ca.jacobian(omega, pm)],
            ["guess", "p"],
            ["omega", "shapes", "d_omega_dp"],
        )

    @cached_property
    def _modes_free(self) -> ca.Function:
        return self._mode_function("free")

    @cached_property
    def _modes_clamped(self) -> ca.Function:
        return self._mode_function("clamped")

    def modes(self, p: np.ndarray, guess: Modes) -> Modes:
        """Refine the modes of ``guess`` with Newton's method on the symbolic model.

        Parameters
        ----------
        p : ndarray, shape (3 + 4n,)
            Parameter vector.
        guess : Modes
            Starting point (e.g. :func:`flexsense.plant.linear.modes`); only its
            frequencies and shapes are used.

        Returns
        -------
        Modes
            Frequencies, shapes and ``∂ω/∂p`` by algorithmic differentiation.
        """
        fn = self._modes_free if guess.boundary == "free" else self._modes_clamped
        z0 = np.concatenate(
            [np.concatenate(([w**2], guess.shapes[:, q])) for q, w in enumerate(guess.omega)]
        )
        omega, shapes, sens = fn(z0, np.asarray(p, dtype=float))
        return Modes(
            omega=np.asarray(omega).ravel(),
            shapes=np.asarray(shapes),
            sensitivity=np.asarray(sens),
            boundary=guess.boundary,
        )


@dataclass(frozen=True)
class LoopLaw:
    """The sampled-data law applied at every sample by :func:`sampled_loop`.

    Attributes
    ----------
    kp : float
        Proportional gain [A/rad]; 0 with ``kd`` = 0 means open loop.
    kd : float
        Derivative gain [A·s/rad], on the filtered backward-difference velocity.
    i_max : float
        Current saturation [A] (``inf`` for none).
    velocity_pole : float
        Pole of the first-order velocity filter, ``exp(−ω_f dt)``, in [0, 1).
    quantum : float
        Encoder resolution [rad]; 0 for an exact position measurement.
    coulomb : float
        Coulomb friction F_c [N·m] (the mean of the two directions).
    offset : float
        Constant load torque on the motor [N·m].
    coulomb_asymmetry, viscous_asymmetry : float, optional
        ΔF_c and ΔB_m, half the difference positive − negative direction (0: symmetric;
        :class:`flexsense.plant.Actuator`).
    ground_coulomb : tuple of float, optional
        f_1..f_n [N·m], the chain masses' Coulomb friction to the frame (empty: none).
    """

    kp: float
    kd: float
    i_max: float
    velocity_pole: float
    quantum: float
    coulomb: float
    offset: float
    coulomb_asymmetry: float = 0.0
    viscous_asymmetry: float = 0.0
    ground_coulomb: tuple[float, ...] = ()

    @property
    def closed(self) -> bool:
        return self.kp != 0.0 or self.kd != 0.0


def sampled_loop(
    ad: np.ndarray,
    bd: np.ndarray,
    motor_torque: np.ndarray,
    law: LoopLaw,
    dt: float,
    block: int,
) -> ca.Function:
    """One block of the sampled rig as a CasADi function ``(z0, W) -> (Z, I, F)``.

    The recursion for one sample is::

        θ_q   = quantum · round(θ_m / quantum)                       (encoder)
        v     = pole · v + (1 − pole) (θ_q − θ_q,prev) / dt           (velocity filter)
        i     = sat(i_ff + kp (θ_ref − θ_q) + kd (ω_ref − v), i_max)  (PD loop, or i = i_ff)
        x⁺    = Ad x + Bd (i, τ_ext) − offset · b_m + F · b_m          (ZOH step)

    with the Coulomb torque ``F`` held over the interval and chosen implicitly: the
    torque in [−F_c+, F_c−] that brings the motor velocity at the end of the interval
    closest to zero (time-stepping treatment of dry friction: the motor sticks without
    chatter and slides with F = −F_c± sign(θ̇_m) otherwise). The direction-dependent part
    of the viscous friction, ``−ΔB_m |θ̇_m|``, is a torque held over the interval at its
    value at the start (first order in dt; the symmetric part B_m is in Ad, exact); it is
    included in ``F``. The chain masses' Coulomb friction to the frame is treated alike,
    mass by mass after the motor's (one Gauss–Seidel sweep of the implicit choice: exact
    while the masses slide, a stuck mass held within its bound).

    Parameters
    ----------
    ad, bd : ndarray
        Exact ZOH matrices, shapes (nx, nx) and (nx, 1+n).
    motor_torque : ndarray, shape (nx,)
        ZOH response ``b_m`` of the state to a unit torque on the motor held one sample.
    law : LoopLaw
    dt : float
        Sample interval [s].
    block : int
        Number of samples per call.

    Returns
    -------
    casadi.Function
        ``z0`` (nx + 2,) = (x, θ_q,prev, v); ``W`` (3 + n, block) rows
        (i_ff, θ_ref, ω_ref, τ_ext,1..n); outputs the states after each sample
        ``Z`` (nx + 2, block), the applied current ``I`` and the Coulomb torque ``F``,
        each (1, block).
    """
    nx, nu = bd.shape
    size = nx // 2
    z = ca.SX.sym("z", nx + 2)
    w = ca.SX.sym("w", 2 + nu)
    x, qprev, vel = z[:nx], z[nx], z[nx + 1]
    theta = x[0]
    if law.quantum > 0.0:
        theta_q = law.quantum * ca.floor(theta / law.quantum + 0.5)
    else:
        theta_q = theta
    vel_new = law.velocity_pole * vel + (1.0 - law.velocity_pole) * (theta_q - qprev) / dt
    if law.closed:
        i_cmd = w[0] + law.kp * (w[1] - theta_q) + law.kd * (w[2] - vel_new)
        if np.isfinite(law.i_max):
            i_cmd = ca.fmin(ca.fmax(i_cmd, -law.i_max), law.i_max)
    else:
        i_cmd = w[0]
    u = ca.vertcat(i_cmd, w[3:])
    bm = ca.DM(motor_torque)
    x_free = ca.DM(ad) @ x + ca.DM(bd) @ u - law.offset * bm
    viscous = ca.SX(0.0)
    if law.viscous_asymmetry != 0.0:
        viscous = -law.viscous_asymmetry * ca.fabs(x[size])
        x_free = x_free + viscous * bm
    if law.coulomb > 0.0:
        b_omega = float(motor_torque[size])
        f_stick = -x_free[size] / b_omega
        fric = ca.fmin(ca.fmax(f_stick, -(law.coulomb + law.coulomb_asymmetry)),
                       law.coulomb - law.coulomb_asymmetry)
        x_next = x_free + fric * bm
        fric = fric + viscous
    else:
        fric = viscous
        x_next = x_free
    for i, f_i in enumerate(law.ground_coulomb, start=1):  # unit torque on mass i: bd[:, i]
        if f_i > 0.0:
            b_i = ca.DM(bd[:, i])
            held = ca.fmin(ca.fmax(-x_next[size + i] / float(bd[size + i, i]), -f_i), f_i)
            x_next = x_next + held * b_i
    step = ca.Function("step", [z, w], [ca.vertcat(x_next, theta_q, vel_new), i_cmd, fric])
    return step.mapaccum("block", block, [0], [0])


class BlockRunner:
    """A :func:`sampled_loop` block function called through CasADi's buffer interface:
    its arguments and results are the caller's numpy memory, so no block is converted
    (the conversions took 29 % of the simulator's time, the virtual machine 58 %).

    With ``compiled`` the function is first compiled by CasADi's JIT (``compiler:
    shell``: the system's C compiler, ``-O2``; about 0.3 s): measured 57 ns per sample at
    3 masses and 220 at 10, against 1.6 and 5.4 µs in the virtual machine. Where no
    compiler runs, the virtual machine is used (:attr:`compiled` says which).

    Parameters
    ----------
    fn : casadi.Function
        ``(z0, W) -> (Z, I, F)`` of :func:`sampled_loop`.
    compiled : bool
        Compile it first.
    """

    def __init__(self, fn: ca.Function, compiled: bool) -> None:
        self.compiled = False
        if compiled:
            try:
                args = fn.mx_in()
                # the generated source in the temporary folder, never the user's
                # working folder (CasADi's default), where an abrupt exit would leave it
                fn = ca.Function(fn.name(), args, fn.call(args),
                                 {"jit": True, "compiler": "shell",
                                  "jit_options": {"flags": ["-O2"], "verbose": False,
                                                  "directory": tempfile.gettempdir() + os.sep}})
                self.compiled = True
            except RuntimeError:  # no C compiler here: the virtual machine
                pass
        buffer, self._evaluate = fn.buffer()
        # Any: CasADi's stubs ask set_arg/set_res for a size its wrapper does not take
        self._buffer: Any = buffer
        self._lock = threading.Lock()  # one buffer: one block at a time (a kept runner)

    def __call__(self, z0: np.ndarray, w: np.ndarray, z: np.ndarray, current: np.ndarray,
                 friction: np.ndarray) -> None:
        """One block: from state ``z0`` (nz,) with inputs ``w`` (block, nw) into ``z``
        (block, nz), ``current`` and ``friction`` (block,). Every array C-contiguous
        (a (block, k) array in C order is CasADi's (k, block) in column order).

        Parameters
        ----------
        z0, w : ndarray
        z, current, friction : ndarray
            Written.
        """
        with self._lock:
            self._buffer.set_arg(0, z0.data)  # .data: the array's memoryview, no copy
            self._buffer.set_arg(1, w.reshape(-1).data)
            self._buffer.set_res(0, z.reshape(-1).data)
            self._buffer.set_res(1, current.data)
            self._buffer.set_res(2, friction.data)
            self._evaluate()
