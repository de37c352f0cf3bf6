"""Model-based external-torque estimation: augmented-state Kalman filter and RTS smoother.

The identified plant (actuator and chain, :mod:`flexsense.plant.linear`) is augmented with
the external torque on the named masses as extra states, modelled as one of the random
processes of :mod:`.torque_model` (random walk, integrated or double-integrated random
walk, harmonic).

Inputs: the motor current (held over each sample), and the Coulomb friction and offset as
known motor torques (``−F_c sign θ̇ − offset``, the sign taken from the data; F_c± per
direction when the plant's differ, :meth:`flexsense.plant.Actuator.coulomb_torque`; the
linear model has the viscous friction's mean B_m, and its direction-dependent part ``−ΔB_m
|θ̇_m|`` is a known torque on the motor where the caller has the speed: a load on mass 0,
as :func:`flexsense.estimate_log` gives it); the chain masses' Coulomb friction to the
frame likewise, as ``−f_i sign θ̇_m`` (the motor's direction: the chain turns with it away
from reversals), each with its own uncertainty ``2 f_i`` as the motor's. Measurement: the
encoder position, variance ``q²/12`` for an encoder of resolution q. The current sensor's
noise σ_i acts as process noise ``k_t σ_i`` on the motor torque, held over the sample; the
torque states' intensity is ``torque_intensity``. Everything is discretised exactly
(zero-order hold, Van Loan for the noise).

Three modes, one model: the steady-state filter (:class:`SteadyStateKalman`, causal, with
``step`` and ``run``), the time-varying filter (:func:`kalman_filter`, per-sample
covariance, a Python loop: meant for short logs and as a reference), and the
Rauch–Tung–Striebel smoother with the steady-state gains (:func:`rts_smoother`, zero lag,
offline, :mod:`.smoother`). The steady-state filter and smoother are linear time-invariant
recursions: they are run in the eigenvector coordinates of their transition matrix, as
independent first-order recursions through :func:`scipy.signal.lfilter`, not a Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike

from ..dsp.filters import check_sample
from ..dsp.modal import ModalRecursion
from ..errors import ConfigError, ObserverDesignError
from ..plant.linear import discretize_state_space, shaft_torque_row, state_matrices
from ..plant.parameters import Plant
from ..plant.simulate import DEFAULT_CURRENT_NOISE, DEFAULT_ENCODER_RESOLUTION
from ..records import Record
from .kalman_rows import checked_signals, input_rows
from .riccati import steady_state
from .torque_model import TorqueModel

__all__ = ["KalmanDesign", "kalman_design", "SteadyStateKalman",
           "KalmanEstimate", "kalman_filter", "estimate_of"]

@dataclass(frozen=True)
class KalmanDesign(Record):
    """The discretised augmented model and its steady-state filter and smoother gains.

    ``x[k+1] = A x[k] + B u[k] + w``, ``y[k] = C x[k] + v``, ``u = (i_m, friction torque)``.
    ``torque_rows`` select the external-torque states (one per mass in ``masses``).

    Attributes
    ----------
    a, b, c : ndarray
        The discrete augmented model: (n_x, n_x), (n_x, n_u), (n_y, n_x) for n_y encoders
        and transducers; the inputs (i_m, friction torque, known loads, and the friction
        sign when the chain has Coulomb friction to the frame).
    q, r : ndarray
        Process and measurement noise covariances.
    gain : ndarray, shape (n_x, n_y)
        K: ``x[k|k] = x[k|k−1] + K (y − C x[k|k−1])``.
    p_pred, p_filt : ndarray, shape (n_x, n_x)
        Steady-state P[k|k−1] and P[k|k].
    smoother_gain : ndarray, shape (n_x, n_x)
        RTS ``J = P[k|k] Aᵀ P[k+1|k]⁻¹``.
    p_smooth : ndarray, shape (n_x, n_x)
        Steady-state smoothed covariance.
    torque_rows : tuple of int
        Rows of the external-torque states.
    masses : tuple of int
        The masses they act on (0: the motor).
    loads : tuple of int
        The masses with a known load torque (``load_torque_i``; 0: a known torque on the
        motor), inputs after the current and the friction torque.
    riccati : str
        How the steady-state equations were solved (:mod:`.riccati`): ``"schur"``, or
        ``"doubling"`` for a long chain whose states span too many decades for it.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    q: np.ndarray
    r: np.ndarray
    gain: np.ndarray            # K: x[k|k] = x[k|k-1] + K (y − C x[k|k-1])
    p_pred: np.ndarray          # steady-state P[k|k-1]
    p_filt: np.ndarray          # steady-state P[k|k]
    smoother_gain: np.ndarray   # RTS J = P[k|k] Aᵀ P[k+1|k]⁻¹
    p_smooth: np.ndarray        # steady-state smoothed covariance
    torque_rows: tuple[int, ...]
    masses: tuple[int, ...]
    loads: tuple[int, ...] = ()
    riccati: str = "schur"


def _augment(plant: Plant, model: TorqueModel
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, ...], tuple[int, ...]]:
    a, b = state_matrices(plant)
    n = a.shape[0]
    size = plant.n_dof
    masses = model.masses or (plant.n_masses,)
    for m in masses:
        if not 0 <= m <= plant.n_masses:
            raise ConfigError(f"torque model: mass {m} does not exist (0 is the motor, the "
                              f"chain has {plant.n_masses})")
    per = model.order
    na = n + per * len(masses)
    aa = np.zeros((na, na))
    aa[:n, :n] = a
    gw = np.zeros((na, len(masses)))
    rows = []
    for j, m in enumerate(masses):
        r0 = n + per * j
        rows.append(r0)
        inertia = plant.inertias[m]  # (J_m, J_1, ..., J_n)
        aa[size + m, r0] = 1.0 / inertia  # the torque accelerates mass m
        for i in range(per - 1):          # τ, τ̇, (τ̈): a chain of integrators
            aa[r0 + i, r0 + i + 1] = 1.0
        if model.kind == "harmonic":
            aa[r0 + 1, r0] = -model.frequency**2
        gw[r0 + per - 1, j] = 1.0         # the white noise drives the last one
    bb = np.zeros((na, 2))
    bb[:n, 0] = b[:, 0]                                   # current
    bb[size, 1] = 1.0 / plant.actuator.inertia            # a torque on the motor
    return aa, bb, gw, tuple(rows), masses


def _van_loan(a: np.ndarray, qc: np.ndarray, dt: float) -> np.ndarray:
    """The sampled process noise ``∫₀^dt e^{Aτ} Qc e^{Aᵀτ} dτ`` (Van Loan's block
    exponential). Its block holds ``e^{−A h}``, which overflows for a stiff chain's fast
    modes (the unlumped Aalto bench: e^{400}); so it is taken over ``h = dt / 2^s`` and
    doubled back, ``Q(2h) = Q(h) + Φ(h) Q(h) Φ(h)ᵀ``, ``Φ(2h) = Φ(h)²``
    (exact: the integral's semigroup property) with ``ρ(A) h ≤ 50`` (e^50 is far from
    overflowing): ``s = 0``, the one exponential over ``dt`` as before, for every rig
    whose fastest mode has ``|λ| dt ≤ 50`` (the lumped Aalto bench: 19)."""
    na = a.shape[0]
    radius = float(np.max(np.abs(np.linalg.eigvals(a)))) if na else 0.0
    squarings = max(0, math.ceil(math.log2(max(radius * dt / 50.0, 1.0))))
    h = dt / 2**squarings
    big = np.zeros((2 * na, 2 * na))
    big[:na, :na] = -a
    big[:na, na:] = qc
    big[na:, na:] = a.T
    e = scipy.linalg.expm(big * h)
    phi = e[na:, na:].T
    q = phi @ e[:na, na:]
    for _ in range(squarings):
        q = q + phi @ q @ phi.T
        phi = phi @ phi
    return np.asarray(q)


def _observable(a: np.ndarray, c: np.ndarray, dt: float) -> bool:
    """Detectability by the Popov–Belevitch–Hautus test: ``[λI − A; C]`` has full column
    rank at every marginal eigenvalue λ of A (balanced, C scaled to A's norm): those that
    decay by less than 0.1 % per sample (Re λ dt ≥ −1e-3) — the rigid motion, the torque
    model's integrators or its harmonic, an undamped mode. Better conditioned than the rank
    of the observability matrix, whose powers of A span many decades once the model has a
    few integrators. A stable mode need not be seen (the filter needs detectability, and
    an external torque that cannot be told apart is a marginal direction); testing every
    mode refused the unlumped Aalto bench, whose two identical 90 N·m/rad stages give a
    mode the motor cannot see (decaying at 378 rad/s) and whose stiff springs between
    grams of inertia give overdamped modes at 2e3–4e5 rad/s seen only to rounding."""
    # balanced first (a diagonal similarity, D⁻¹ A D and C D): a chain with stiff springs
    # spans many decades in A, and the unbalanced test calls observable models unobservable
    ab, (d, _) = scipy.linalg.matrix_balance(a, permute=False, separate=True)
    cb = c * d[None, :]
    cb = cb / max(np.linalg.norm(cb, 2), 1e-300) * np.linalg.norm(ab, 2)
    scale = 2.0 * np.linalg.norm(ab, 2)
    for lam in np.linalg.eigvals(ab):
        if lam.real * dt < -1e-3:
            continue
        m = np.vstack([lam * np.eye(ab.shape[0]) - ab, cb])
        if np.linalg.svd(m, compute_uv=False)[-1] < 1e-10 * scale:
            return False
    return True


# its options are keyword-only, as scipy's
def kalman_design(plant: Plant, dt: float, *, model: TorqueModel = TorqueModel(),  # noqa: PLR0913
                  current_noise: float = DEFAULT_CURRENT_NOISE,
                  encoder_resolution: float = DEFAULT_ENCODER_RESOLUTION,
                  position_noise: float | None = None,
                  friction_noise: float | None = None,
                  encoders: Sequence[int] = (0,),
                  loads: Sequence[int] = (),
                  transducers: Sequence[int] = (),
                  transducer_noise: float | None = None) -> KalmanDesign:
    """Discretise the augmented model and solve for the steady-state filter and smoother.

    Parameters
    ----------
    plant : Plant
        Identified actuator and chain.
    dt : float
        Sample interval [s].
    model : TorqueModel
    current_noise : float
        Current-sensor noise σ_i [A] (process noise k_t σ_i on the motor torque).
    encoder_resolution : float
        Encoder quantum q [rad]; the position noise is ``q/√12`` unless ``position_noise``.
    position_noise : float, optional
        Position measurement noise [rad], overriding the quantization value.
    friction_noise : float, optional
        Extra white torque noise on the motor [N·m per sample] for what the friction model
        misses (a stuck motor's friction is anywhere in [−F_c, F_c]); default 2 F_c, which
        covers that range (without it the filter blames the stuck motor's friction on
        the external torque).
    encoders : sequence of int, optional
        The masses with an encoder, the measurements in this order: 0 the motor (first,
        when it has one), i chain mass i (``position_i`` of a log); each with the same
        quantum.
    loads : sequence of int, optional
        Masses with a known (measured) load torque, ``load_torque_i`` of a log: inputs of
        the model, in this order after the current and the friction torque. 0 is a known
        torque on the motor (what :func:`flexsense.estimate_log` gives the direction-dependent
        part of the motor's viscous friction, ``−ΔB_m |θ̇_m|``, as).
    transducers : sequence of int, optional
        Springs with a torque transducer (``shaft_torque_i``), measurements after the
        encoders, in this order.
    transducer_noise : float, optional
        Their noise σ [N·m] (needed with ``transducers``: it sets their weight).

    Returns
    -------
    KalmanDesign

    Raises
    ------
    ObserverDesignError
        If an external torque cannot be told apart from the motor-side data
        (unobservable), or the Riccati equation has no stabilising solution.
    """
    aa, bb, gw, rows, masses = _augment(plant, model)
    na = aa.shape[0]
    where = list(encoders)
    if not where or 0 in where[1:] or len(set(where)) != len(where) or not all(
            isinstance(m, int) and 0 <= m <= plant.n_masses for m in where):
        raise ConfigError(f"encoders: expected the motor (0) first if it has one, then "
                          f"distinct chain masses 1..{plant.n_masses}, found {where!r}")
    c = np.zeros((len(where) + len(transducers), na))
    c[np.arange(len(where)), where] = 1.0
    if transducers and not (transducer_noise is not None and transducer_noise > 0):
        raise ConfigError(f"transducer_noise: the torque transducers on springs "
                          f"{list(transducers)} need their noise σ > 0 [N m], found "
                          f"{transducer_noise!r}")
    for j, spring in enumerate(transducers):  # a shaft's torque, on (q, q̇)
        row = shaft_torque_row(plant, spring)
        c[len(where) + j, :row.size] = row
    known = list(loads)
    if len(set(known)) != len(known) or not all(isinstance(m, int) and 0 <= m <= plant.n_masses
                                                for m in known):
        raise ConfigError(f"loads: expected distinct masses 0..{plant.n_masses} (0: the "
                          f"motor), found {known!r}")
    # a unit torque on each mass, as the state matrices' τ_ext inputs (the motor's column
    # per N·m, not per A)
    b_ext = state_matrices(plant)[1]
    b_ext[:, 0] /= plant.actuator.torque_constant
    if known:  # on each loaded mass
        extra = np.zeros((na, len(known)))
        extra[:b_ext.shape[0]] = b_ext[:, known]
        bb = np.hstack([bb, extra])
    ground = [] if plant.chain is None else [
        (m, f) for m, f in enumerate(plant.chain.ground_coulomb, start=1) if f > 0]
    if ground:  # on each mass with Coulomb friction to the frame
        extra = np.zeros((na, len(ground)))
        extra[:b_ext.shape[0]] = b_ext[:, [m for m, _ in ground]]
        bb = np.hstack([bb, extra])
    if not _observable(aa, c, dt):
        raise ObserverDesignError(
            f"the external torques on masses {', '.join(map(str, masses))} cannot be told "
            f"apart from the motor-side data (the augmented model is not observable from the "
            f"encoder); estimate one torque (e.g. on the last mass) instead")
    ad, bd = discretize_state_space(aa, bb, dt)
    unit = bd[:, bd.shape[1] - len(ground):]
    if ground:  # one input, the friction sign, drives −f_i sign on every such mass
        bd = np.hstack([bd[:, :bd.shape[1] - len(ground)],
                        -unit @ np.array([[f] for _, f in ground])])
    # process noise: current noise held on the motor torque, white torque-state drive (Van Loan)
    kt = plant.actuator.torque_constant
    qc = np.zeros((na, na))
    qc += gw @ (model.noise_intensity * np.eye(len(masses))) @ gw.T
    q = _van_loan(aa, qc, dt)
    fn = 2.0 * plant.actuator.coulomb_friction if friction_noise is None else friction_noise
    held = np.float64(kt * current_noise) ** 2 + np.float64(fn) ** 2  # inf, not an error
    q = q + held * (bd[:, 1:2] @ bd[:, 1:2].T)
    for j, (_, f) in enumerate(ground):  # what each mass's friction model misses, as the motor's
        q = q + (2.0 * f) ** 2 * np.outer(unit[:, j], unit[:, j])
    q = 0.5 * (q + q.T) + 1e-18 * np.eye(na)
    if not np.all(np.isfinite(q)):
        raise ObserverDesignError(f"the process noise overflows (current noise {current_noise:g}, "
                                  f"torque intensity {model.noise_intensity:g}): give values "
                                  f"of the size the rig has")
    pn = encoder_resolution / math.sqrt(12) if position_noise is None else position_noise
    if not pn > 0:
        raise ConfigError("position noise must be > 0 (give position_noise for an exact encoder)")
    r = np.diag([pn**2] * len(where) + [(transducer_noise or 0.0) ** 2] * len(transducers))
    solved = steady_state(ad, c, q, r)
    return KalmanDesign(a=ad, b=bd, c=c, q=q, r=r, gain=solved.gain, p_pred=solved.p_pred,
                        p_filt=solved.p_filt, smoother_gain=solved.smoother_gain,
                        p_smooth=solved.p_smooth, torque_rows=rows, masses=tuple(masses),
                        loads=tuple(loads), riccati=solved.riccati)


@dataclass(frozen=True)
class KalmanEstimate(Record):
    """States and external torque over a log (time on axis 0).

    Attributes
    ----------
    states : ndarray, shape (N, n_states)
        Augmented state estimates (q, q̇, torque states).
    tau_ext : ndarray, shape (N, n_torques)
        External torque on each modelled mass [N·m].
    tau_ext_std : ndarray, shape (n_torques,)
        Its steady-state standard deviation [N·m] (±2σ bands).
    theta : ndarray, shape (N, n)
        θ̂_1..θ̂_n [rad].
    """

    states: np.ndarray
    tau_ext: np.ndarray
    tau_ext_std: np.ndarray
    theta: np.ndarray



class SteadyStateKalman:
    """Causal steady-state Kalman filter with a streaming and a batch face.

    The filtered estimate ``x[k|k] = (I − K C) x[k|k−1] + K y[k]`` with the prediction
    ``x[k+1|k] = A x[k|k] + B u[k]``; as an LTI system in (y, u) it runs in modal form.

    Parameters
    ----------
    plant : Plant
        The model the design was made for (its inputs: current, friction sign).
    design : KalmanDesign
        From :func:`kalman_design`.

    Examples
    --------
    >>> import numpy as np
    >>> from flexsense import SteadyStateKalman, kalman_design, preset
    >>> from flexsense.plant import interaction_run
    >>> from flexsense.dsp import friction_sign
    >>> plant = preset("table1")
    >>> run = interaction_run(plant, 2.0, n_samples=4000)
    >>> kf = SteadyStateKalman(plant, kalman_design(plant, 1e-3))
    >>> sign = friction_sign(run.position, 1e-3, 100.0, causal=True)
    >>> est = kf.run(run.current, run.position, sign)
    >>> est.tau_ext.shape
    (4000, 1)
    """

    def __init__(self, plant: Plant, design: KalmanDesign) -> None:
        self.plant, self.design = plant, design
        self._ikc = ikc = np.eye(design.a.shape[0]) - design.gain @ design.c
        # prediction recursion: x[k+1|k] = A (I−KC) x[k|k−1] + A K y[k] + B u[k]
        self._pred = ModalRecursion(design.a @ ikc, np.hstack([design.a @ design.gain, design.b]))
        self._y = np.zeros(design.c.shape[0])

    @property
    def prediction(self) -> ModalRecursion:
        """The recursion of x[k+1|k] over the rows of :func:`input_rows` (what the smoother
        runs chunk by chunk, with its snapshots)."""
        return self._pred

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Start again: at rest (zero state, as at construction), or at the predicted state
        ``x0`` = x[0|−1] (:func:`flexsense.observers.start.start_state` gives it from a
        log's first samples, for a log that opens with the rig moving).

        Parameters
        ----------
        x0 : ndarray, shape (n_x,), optional
        """
        self._pred.reset(x0)
        self._y = np.zeros(self.design.c.shape[0])

    def step(self, current: float, position: float | ArrayLike, friction_sign: float,
             loads: ArrayLike | None = None) -> np.ndarray:
        """x[k|k] from this sample (and advance): :meth:`correct`, then :meth:`advance`.

        Parameters
        ----------
        current : float
            i_m [A], held over the interval that follows.
        position : float or array_like
            Encoder sample θ_m at sample k [rad] (one per encoder of the design).
        friction_sign : float
            sign(θ̇_m) for the friction input.
        loads : array_like, optional
            The known load torques of the design's ``loads`` [N·m].

        Returns
        -------
        ndarray, shape (n_x,)
            x[k|k].

        Raises
        ------
        DataError
            A sample that is not finite (the state unchanged).
        """
        x = self.correct(position)
        self.advance(current, friction_sign, loads)
        return x

    def correct(self, position: float | ArrayLike) -> np.ndarray:
        """x[k|k] from the encoder sample y at k [rad], before the current of sample k is
        known (x[k|k] does not depend on it): the first half of a closed-loop step.

        Parameters
        ----------
        position : float or array_like
            θ_m at sample k [rad] (one per encoder of the design).

        Returns
        -------
        ndarray, shape (n_x,)
            x[k|k].

        Raises
        ------
        DataError
            A position that is not finite (the state unchanged).
        """
        y = np.atleast_1d(np.asarray(position, dtype=float))
        check_sample(position=y)
        self._y = y
        return np.asarray(self._ikc @ self._pred.state + self.design.gain @ self._y)

    def advance(self, current: float, friction_sign: float,
                loads: ArrayLike | None = None) -> None:
        """Predict to sample k+1 with the current [A] held over this interval and the
        friction sign; the second half of a closed-loop step (after :meth:`correct`).

        Parameters
        ----------
        current : float
            [A].
        friction_sign : float
        loads : array_like, optional
            The known load torques of the design's ``loads`` [N·m].

        Raises
        ------
        DataError
            A sample that is not finite (the state unchanged).
        """
        check_sample(current=current, friction_sign=friction_sign,
                     **({} if loads is None else {"loads": np.asarray(loads, dtype=float)}))
        self._pred.step(input_rows(self.plant, self._y.size, current, self._y, friction_sign,
                                   None if loads is None else np.atleast_2d(loads))[:, 0])

    def run(self, current: np.ndarray, position: np.ndarray, friction_sign: np.ndarray,
            loads: np.ndarray | None = None) -> KalmanEstimate:
        """The filter over a whole log (equal to :meth:`step` sample by sample to 1e-12).

        Parameters
        ----------
        current, friction_sign : ndarray, shape (N,)
            i_m [A], sign(θ̇_m).
        position : ndarray, shape (N,) or (N, n_y)
            θ_m [rad] (and the chain encoders of the design, in its order).
        loads : ndarray, shape (N, n_l), optional
            The known load torques of the design's ``loads`` [N·m].

        Returns
        -------
        KalmanEstimate
            x[k|k] for every sample, the external torque and its ±σ.

        Raises
        ------
        DataError
            Arrays of shapes that do not fit together or the design's measurements.
        """
        y, xp = self._predicted(current, position, friction_sign, loads)
        xf = xp @ self._ikc.T + y @ self.design.gain.T
        return estimate_of(self.plant, self.design, xf, self.design.p_filt)


    def innovations(self, current: np.ndarray, position: np.ndarray,
                    friction_sign: np.ndarray, loads: np.ndarray | None = None) -> np.ndarray:
        """The innovations ``y[k] − C x[k|k−1]`` over a log, from the present state (call
        :meth:`reset` first); their covariance is ``C P_pred Cᵀ + R`` when the model is
        right (the prediction-error likelihood of :mod:`.tuning`).

        Parameters
        ----------
        current, friction_sign : ndarray, shape (N,)
        position : ndarray, shape (N,) or (N, n_y)
        loads : ndarray, shape (N, n_l), optional

        Returns
        -------
        ndarray, shape (N, n_y)

        Raises
        ------
        DataError
            As :meth:`run`.
        """
        y, xp = self._predicted(current, position, friction_sign, loads)
        return np.asarray(y - xp @ self.design.c.T)

    def _predicted(self, current: np.ndarray, position: np.ndarray, friction_sign: np.ndarray,
                   loads: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """The measurements (N, n_y), checked, and x[k|k−1] over them from the present state."""
        current, y, friction_sign = checked_signals(current, position, friction_sign,
                                                    self.design.c.shape[0])
        rows = input_rows(self.plant, y.shape[1], current, y, friction_sign, loads)
        return y, self._pred.run_rows(rows).T


def estimate_of(plant: Plant, d: KalmanDesign, x: np.ndarray, p: np.ndarray) -> KalmanEstimate:
    """The estimate record of states ``x`` (filtered or smoothed) with covariance ``p``:
    the external torque and its ±σ, the chain's angles.

    Parameters
    ----------
    plant : Plant
    d : KalmanDesign
    x : ndarray, shape (N, n_x)
    p : ndarray, shape (n_x, n_x)
        The states' steady-state covariance (``p_filt`` or ``p_smooth``).

    Returns
    -------
    KalmanEstimate
    """
    rows = list(d.torque_rows)
    size = plant.n_dof
    return KalmanEstimate(states=x, tau_ext=x[:, rows],
                          tau_ext_std=np.sqrt(np.diag(p)[rows]), theta=x[:, 1:size])


def kalman_filter(plant: Plant, design: KalmanDesign, current: np.ndarray, position: np.ndarray,
                  friction_sign: np.ndarray, *, p0: np.ndarray | None = None,
                  loads: np.ndarray | None = None,
                  x0: np.ndarray | None = None) -> KalmanEstimate:
    """Time-varying Kalman filter (covariance propagated every sample; Python loop).

    Parameters
    ----------
    plant : Plant
    design : KalmanDesign
    current, friction_sign : ndarray, shape (N,)
        i_m [A], sign(θ̇_m).
    position : ndarray, shape (N,) or (N, n_y)
        θ_m [rad] (and the chain encoders of the design, in its order).
    p0 : ndarray, shape (n_x, n_x), optional
        Initial covariance (default the steady-state P[k|k−1]).
    loads : ndarray, shape (N, n_l), optional
        The known load torques of the design's ``loads`` [N·m].
    x0 : ndarray, shape (n_x,), optional
        The first predicted state x[0|−1] (default rest; :func:`.start.start_state`).

    Returns
    -------
    KalmanEstimate

    Raises
    ------
    DataError
        Arrays of different shapes.
    """
    current, position, friction_sign = checked_signals(current, position, friction_sign, design.c.shape[0])
    d = design
    n_y = d.c.shape[0]
    u = input_rows(plant, n_y, current, position, friction_sign, loads)[n_y:].T  # u[k]: no y
    na = d.a.shape[0]
    x = np.zeros(na) if x0 is None else np.asarray(x0, dtype=float).copy()
    p = np.eye(na) * 1e-2 if p0 is None else p0.copy()
    out = np.empty((current.size, na))
    c = d.c
    scalar = c.shape[0] == 1  # one encoder: a division, not a solve, per sample
    for k in range(current.size):
        pc = p @ c.T
        s = c @ pc + d.r
        kk = pc / s[0, 0] if scalar else np.linalg.solve(s, pc.T).T
        x = x + kk @ (position[k] - c @ x)
        p = p - kk @ pc.T
        out[k] = x
        x = d.a @ x + d.b @ u[k]
        p = d.a @ p @ d.a.T + d.q
    return estimate_of(plant, d, out, p)
