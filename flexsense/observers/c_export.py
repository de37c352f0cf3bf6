"""The steady-state Kalman filter as dependency-free C99, for the drive.

:func:`export_kalman_c` writes what :class:`.SteadyStateKalman` and the estimate's causal
friction sign compute, sample by sample, from the same design objects, so the two cannot
drift: per sample ``k``,

1. the friction sign ``s[k] = sign(D(z) θ_m[k])``, ``D`` the causal proper derivative
   ``s (ω_f/(s+ω_f))²`` of :func:`flexsense.dsp.friction_sign` (its ``b``, ``a`` in
   transposed direct form II, as :func:`scipy.signal.lfilter` runs it);
2. the correction ``x[k|k] = (I − K C) x[k|k−1] + K y[k]`` — τ̂_ext is its torque state,
   ``±2σ`` from the steady-state ``P[k|k]``, τ̂_ref its reflected-torque row;
3. the prediction ``x[k+1|k] = A (I − K C) x[k|k−1] + A K y[k] + B u[k]`` with
   ``u = (i_m, −F_c(s) − offset[, s])`` (:func:`.kalman_rows.input_rows`: the Coulomb torque per
   direction, the sign again for friction to the frame).

The module: ``flexsense_est.h`` / ``flexsense_est.c`` with a state struct, ``*_init``,
``*_reset``, ``*_step(state, input, position, out)``, fixed-size arrays, no ``malloc``,
no libm (nothing it computes needs one), ``float`` or ``double`` (``fs_real``), the
constants with their provenance in a comment block. The Python recursion runs in modal
coordinates and the C one densely: they agree to rounding (measured in the tests). A
position that wraps (an encoder counter, an angle in [−π, π)) is unwrapped first
(``wrap``). :func:`export_observers_c` writes the paper's causal observers the same way
(disturbance, reflected torque, and the chain to τ̂_ext). A saturation of the estimate
(``limit``) clips the outputs, not the state: the Python estimators have none, and the C
module's clipped ``tau_ext`` is theirs through ``numpy.clip`` (tested). The C text is
package data (``c_templates/*.in``, :class:`string.Template` text): the functions here
compute the tables and fill it.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from importlib import resources
from string import Template

import numpy as np

from ..dsp import DiscreteFilter
from ..dsp.differentiators import proper_derivative
from ..dsp.friction import CAUSAL_ORDER
from ..errors import ConfigError
from ..plant import Plant, output_matrix
from .kalman import KalmanDesign
from .paper import PaperEstimator

__all__ = ["export_kalman_c", "export_observers_c", "REALS", "PREFIX", "REBASE_AT", "MAX_INPUT",
           "MAX_POSITION"]

#: How far [rad or m] the motor's state may move from the base before the base follows.
REBASE_AT = 0.125
#: The floating-point types the module can be written for, and its names' prefix.
REALS = ("double", "float")
PREFIX = "flexsense"


#: A sample's input [A or N·m] and position [rad or m] beyond these are bad samples (the
#: Kalman module's defaults: far beyond any drive, within the range where the filter's
#: arithmetic stays exact enough).
MAX_INPUT = 1e6
MAX_POSITION = 1e9
#: The C text of the modules: package data files beside this module (``c_templates/``),
#: ``string.Template`` text whose ``${NAME}`` are filled here.
TEMPLATES = resources.files(__package__) / "c_templates"


@functools.cache
def _text(name: str) -> str:
    """A template file's text (``c_templates/NAME``), read once per process."""
    return (TEMPLATES / name).read_text(encoding="utf-8")


def _template(name: str) -> Template:
    return Template(_text(name))


def _check_bounds(max_input: float, max_position: float) -> None:
    for name, value in (("max_input", max_input), ("max_position", max_position)):
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"{name}: expected a positive bound, found {value!r}")


def _check_options(real: str, wrap: float, limit: float) -> None:
    if real not in REALS:
        raise ConfigError(f"real: expected one of {', '.join(REALS)}, found {real!r}")
    if not (np.isfinite(wrap) and wrap >= 0):
        raise ConfigError(f"wrap: expected a span >= 0, found {wrap!r}")
    if not (np.isfinite(limit) and limit >= 0):
        raise ConfigError(f"limit: expected a torque >= 0 [N m], found {limit!r}")


def _comment(provenance: Mapping[str, str] | Sequence[tuple[str, str]]) -> str:
    """The provenance as lines of the header's comment block."""
    pairs = provenance.items() if isinstance(provenance, Mapping) else provenance
    return "\n".join(f" *   {k}: {v}" for k, v in pairs)


def _constant_shift(filt: DiscreteFilter) -> np.ndarray:
    """A transposed-direct-form-II state's share of a constant input, per unit: shifting
    the input by ``c`` and the state by ``c`` times this leaves the output as it was, for
    a filter that does not pass a constant (a derivative)."""
    return np.concatenate([np.cumsum(filt.b[::-1])[::-1][1:], [0.0]])[:max(filt.order, 1)]


def _literal(v: float, real: str) -> str:
    text = repr(float(v))
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text + ("f" if real == "float" else "")


def _array(name: str, values: np.ndarray, real: str) -> str:
    flat = [_literal(v, real) for v in np.asarray(values, dtype=float).ravel()]
    rows = [", ".join(flat[i:i + 4]) for i in range(0, len(flat), 4)]
    body = ",\n    ".join(rows)
    return f"static const fs_real {name}[{max(len(flat), 1)}] = {{\n    {body or '0'}\n}};\n"


# its options are keyword-only, as scipy's
def export_kalman_c(plant: Plant, design: KalmanDesign, dt: float, *, bandwidth: float,  # noqa: PLR0913
                    real: str = "double", wrap: float = 0.0, limit: float = 0.0,
                    max_input: float = MAX_INPUT, max_position: float = MAX_POSITION,
                    provenance: Mapping[str, str] | Sequence[tuple[str, str]] = ()
                    ) -> dict[str, str]:
    """The C99 module of the causal steady-state filter (module notes).

    Parameters
    ----------
    plant : Plant
        The plant the design was made for (with k_t = 1 for a drive that gives its torque).
    design : KalmanDesign
        One motor encoder, no known loads, no transducers, one external torque.
    dt : float
        The sample interval the design was made for [s].
    bandwidth : float
        The friction sign's differentiation bandwidth [rad/s] (the estimate's: the plant's
        ``g_ref`` by default).
    real : {"double", "float"}, optional
    wrap : float, optional
        The span [rad or m, the position's unit] after which the drive's position wraps
        (an encoder counter of 2^16 counts: 2^16 times its quantum; an angle reported in
        [−π, π): 2π); the module
        unwraps it (a step of more than half the span is a wrap). 0 (default): none.
    limit : float, optional
        The saturation of the estimate [N·m]: ``tau_ext`` and its bounds are clipped to
        ``±limit`` and ``out.saturated`` says when ``tau_ext`` was; the filter's state is
        not (it keeps tracking, so the estimate leaves the limit as soon as the torque
        does). 0 (default): none.
    max_input, max_position : float, optional
        A sample whose input's or position's magnitude exceeds these (or that is not
        finite) is a bad sample: not used, the state predicted from the last good input,
        ``out.skipped`` set (defaults :data:`MAX_INPUT` [A or N·m], :data:`MAX_POSITION`
        [rad or m]).
    provenance : mapping or sequence of (str, str), optional
        Lines for the comment block (plant file hash, flexsense version, design choices).

    Returns
    -------
    dict
        ``flexsense_est.h`` and ``flexsense_est.c`` → their text.

    Raises
    ------
    ConfigError
        A design the export does not take (several encoders, loads, transducers or
        external torques), or an unknown ``real``.
    """
    _check_options(real, wrap, limit)
    _check_bounds(max_input, max_position)
    if design.c.shape[0] != 1 or design.loads or len(design.torque_rows) != 1:
        raise ConfigError("export: the C module takes the motor's encoder alone, no known "
                          "loads or transducers and one external torque")
    nx = design.a.shape[0]
    act = plant.actuator
    ground = plant.chain is not None and plant.chain.has_ground_coulomb
    b_i, b_fric = design.b[:, 0], design.b[:, 1]     # the current, the friction torque
    b_sign = design.b[:, 2] if ground else np.zeros(nx)
    torque = design.torque_rows[0]
    ref = np.zeros(nx)
    ref[:2 * plant.n_dof] = output_matrix(plant)[2]
    band = 2.0 * float(np.sqrt(design.p_filt[torque, torque]))
    deriv = proper_derivative(1, bandwidth, CAUSAL_ORDER, dt)
    nd = deriv.order
    # the rigid motion: every position through the gears, the chain as one body. Shifting
    # the state along it and the measurement alike changes nothing (C v = 1, A v = v), so
    # positions are kept within ±1 rad of a base: float arithmetic never meets 500 rad
    gears = () if plant.chain is None else plant.chain.gear_ratios
    rigid = np.zeros(nx)
    rigid[:plant.n_dof] = 1.0 / np.concatenate([[1.0], np.cumprod(gears)])
    if not (np.allclose(design.a @ rigid, rigid, rtol=0, atol=1e-9)
            and np.isclose(float(design.c[0] @ rigid), 1.0)):
        rigid[:] = 0.0  # not invariant: no rebasing
    # the derivative filter's state for a constant input: the same shift, exactly
    tail = _constant_shift(deriv)
    header = _template("kalman.h.in").substitute(
        lines=_comment(provenance), real=real, nx=nx, nd=nd, wrap=_literal(wrap, "double"),
        dt=_literal(dt, "double"), limit=_literal(limit, "double"),
        max_input=_literal(max_input, "double"), max_position=_literal(max_position, "double"),
        PREFIX=PREFIX)
    predict = "".join(_array(nm, v, real) for nm, v in (
        ("A", design.a), ("BI", b_i), ("BF", b_fric), ("BS", b_sign)))
    source = _template("kalman.c.in").substitute(
        correct=_array("C", design.c[0], real) + _array("K", design.gain[:, 0], real),
        predict=predict, ref=_array("REF", ref, real), torque=torque,
        band=_literal(band, real), db=_array("DB", deriv.b, real),
        da=_array("DA", deriv.a, real), ds=_array("DS", tail, real),
        v=_array("V", rigid, real), rebase=int(bool(rigid.any())), REBASE_AT=REBASE_AT,
        fc=_literal(act.coulomb_friction, real), dfc=_literal(act.coulomb_asymmetry, real),
        offset=_literal(act.offset, real), clip=_text("clip.c.in"),
        functions=_template("kalman_functions.c.in").substitute(PREFIX=PREFIX,
                                                                 UNWRAP=_text("unwrap.c.in")))
    return {"flexsense_est.h": header, "flexsense_est.c": source}


def _filter_c(name: str, filt: DiscreteFilter, real: str) -> tuple[str, str]:
    """The coefficients of one filter (its state ``s->NAME``) and its step function."""
    n = filt.order
    tables = _array(f"{name}_B", filt.b, real) + (_array(f"{name}_A", filt.a, real) if n else "")
    if n == 0:
        return tables, (f"static fs_real {name}(fs_real *z, fs_real x)\n{{\n    (void)z;\n"
                        f"    return {name}_B[0] * x;\n}}\n")
    body = (f"static fs_real {name}(fs_real *z, fs_real x)\n{{\n"
            f"    fs_real y = {name}_B[0] * x + z[0];\n    int i;\n"
            f"    for (i = 0; i < {n - 1}; ++i) z[i] = {name}_B[i + 1] * x + z[i + 1] - "
            f"{name}_A[i + 1] * y;\n"
            f"    z[{n - 1}] = {name}_B[{n}] * x - {name}_A[{n}] * y;\n    return y;\n}}\n")
    return tables, body


def export_observers_c(estimator: PaperEstimator, *, real: str = "double", wrap: float = 0.0,
                       chain: bool = False, limit: float = 0.0,
                       max_input: float = MAX_INPUT, max_position: float = MAX_POSITION,
                       provenance: Mapping[str, str] | Sequence[tuple[str, str]] = ()
                       ) -> dict[str, str]:
    """The paper's causal observers as C99: the velocity's proper derivative, the
    disturbance observer (eqs. 23–24) and the reflected-torque observer (eq. 30), and with
    ``chain`` the recursive chain observer to τ̂_ext (eqs. 31–33), as
    :class:`.PaperEstimator` steps them.

    Every filter is its :class:`flexsense.dsp.DiscreteFilter`'s ``b``, ``a`` in transposed
    direct form II, as :func:`scipy.signal.lfilter` runs it; the position is kept near a
    base (the velocity filter's state shifted with it) as in :func:`export_kalman_c`.

    Parameters
    ----------
    estimator : PaperEstimator
    real : {"double", "float"}, optional
    wrap : float, optional
        As :func:`export_kalman_c`.
    chain : bool, optional
        The chain observer too: ``out.tau_ext`` (otherwise 0).
    limit : float, optional
        ``out.tau_ext`` clipped to ``±limit`` [N·m], ``out.saturated`` set when it is, as
        in :func:`export_kalman_c`. 0 (default): none.
    max_input, max_position : float, optional
        A sample beyond these (or not finite) is a bad sample: the filters' states are held
        and the last good sample's outputs given again, ``out.skipped`` set (defaults as
        :func:`export_kalman_c`'s).
    provenance : mapping or sequence of (str, str), optional

    Returns
    -------
    dict
        ``flexsense_obs.h`` and ``flexsense_obs.c`` → their text.

    Raises
    ------
    ConfigError
        An unknown ``real``, or a negative ``wrap`` or ``limit``.
    """
    _check_options(real, wrap, limit)
    _check_bounds(max_input, max_position)
    vel = estimator.velocity_filter
    dob_i, dob_w = estimator.dob.filters
    r_i, r_one, r_d, r_w, r_s = estimator.rtob.filters
    parts = [("VEL", vel), ("DOB_I", dob_i), ("DOB_W", dob_w), ("REF_I", r_i),
             ("REF_ONE", r_one), ("REF_D", r_d), ("REF_W", r_w), ("REF_S", r_s)]
    springs, diffs = estimator.chain.filters if chain else ([], [])
    parts += [(f"SPRING{i + 1}", flt) for i, flt in enumerate(springs)]
    parts += [(f"ACC{i + 1}", flt) for i, flt in enumerate(diffs)]
    inertias = estimator.chain.chain.inertias if chain else ()
    # each mass's derivative takes θ_i = θ_m − twists: it moves with the base as the
    # velocity's does (each filter's state shifted by its constant-input share)
    shifts = "".join(_array(f"{nm}_SHIFT", _constant_shift(flt), real)
                     for nm, flt in parts if nm == "VEL" or nm.startswith("ACC"))
    walk = "".join(
        f"    th = th - SPRING{i + 1}(s->spring{i + 1}, tr);\n"
        f"    tr = tr - {_literal(j, real)} * ACC{i + 1}(s->acc{i + 1}, th);\n"
        for i, j in enumerate(inertias))
    moved = "".join(
        f"        for (i = 0; i < {max(flt.order, 1)}; ++i) s->{nm.lower()}[i] -= "
        f"c * {nm}_SHIFT[i];\n" for nm, flt in parts if nm == "VEL" or nm.startswith("ACC"))
    states = "\n".join(f"    fs_real {nm.lower()}[{max(flt.order, 1)}];" for nm, flt in parts)
    code = [_filter_c(nm, flt, real) for nm, flt in parts]
    header = _template("observers.h.in").substitute(
        lines=_comment(provenance), real=real, wrap=_literal(wrap, "double"),
        dt=_literal(estimator.dt, "double"), limit=_literal(limit, "double"),
        max_input=_literal(max_input, "double"), max_position=_literal(max_position, "double"),
        PREFIX=PREFIX, states=states)
    inits = "\n".join(f"    for (i = 0; i < {max(flt.order, 1)}; ++i) s->{nm.lower()}[i] = 0;"
                       for nm, flt in parts)
    functions = _template("observer_functions.c.in").substitute(
        PREFIX=PREFIX, UNWRAP=_text("unwrap.c.in"), INITS=inits, REBASE_AT=REBASE_AT,
        MOVED=moved, WALK=walk, EXT="-tr" if chain else "0")
    source = _template("observers.c.in").substitute(
        tables="".join(t for t, _ in code), shifts=shifts, filters="".join(b for _, b in code),
        clip=_text("clip.c.in"), functions=functions)
    return {"flexsense_obs.h": header, "flexsense_obs.c": source}
