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
module's clipped ``tau_ext`` is theirs through ``numpy.clip`` (tested).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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
#: The unwrapping of a position that wraps, shared by the modules' step functions.
UNWRAP = """    if (FS_WRAP > 0) {  /* unwrap: a step of more than half the span is a wrap */
        double raw = position;
        if (s->started) {
            double step = raw - s->raw;
            if (step > 0.5 * FS_WRAP) s->turns -= FS_WRAP;
            else if (step < -0.5 * FS_WRAP) s->turns += FS_WRAP;
        }
        s->raw = raw;
        s->started = 1;
        position = raw + s->turns;
    }
"""


#: The clipping of the estimate to ±FS_LIMIT: an output stage, the state is left alone.
CLIP = """static fs_real clip(fs_real v, int *hit)
{
    if (v != v) { *hit = 1; return 0; }  /* NaN: saturated, whatever FS_LIMIT is */
    if (FS_LIMIT > 0 && v > (fs_real)FS_LIMIT) { *hit = 1; return (fs_real)FS_LIMIT; }
    if (FS_LIMIT > 0 && v < -(fs_real)FS_LIMIT) { *hit = 1; return -(fs_real)FS_LIMIT; }
    return v;
}
"""


#: The Kalman module's functions (``${PREFIX}``: the names' prefix, ``${UNWRAP}``: the
#: position's unwrapping), after its tables.
KALMAN_FUNCTIONS = Template("""void ${PREFIX}_init(${PREFIX}_state *s)
{
    int i;
    for (i = 0; i < FS_NX; ++i) s->x[i] = 0;
    for (i = 0; i < FS_ND; ++i) s->d[i] = 0;
    s->base = 0.0;
    s->raw = 0.0;
    s->turns = 0.0;
    s->started = 0;
    s->input = 0;
    s->sign = 0;
    s->fric = -OFFSET;
}

void ${PREFIX}_reset(${PREFIX}_state *s, const fs_real x0[FS_NX])
{
    int i;
    ${PREFIX}_init(s);
    if (x0)
        for (i = 0; i < FS_NX; ++i) s->x[i] = x0[i];
}

/* x[k+1|k] from x[k|k] and the sample's input, friction and sign */
static void predict(${PREFIX}_state *s, const fs_real xf[FS_NX], fs_real input, fs_real fr,
                    fs_real sg)
{
    fs_real xn[FS_NX];
    int i, j;
    for (i = 0; i < FS_NX; ++i) {
        fs_real acc = BI[i] * input + BF[i] * fr + BS[i] * sg;
        for (j = 0; j < FS_NX; ++j) acc += A[i * FS_NX + j] * xf[j];
        xn[i] = acc;
    }
    for (i = 0; i < FS_NX; ++i) s->x[i] = xn[i];
}

/* the outputs of a state (the corrected one, or a bad sample's prediction) */
static void emit(const fs_real x[FS_NX], fs_real sg, ${PREFIX}_out *out)
{
    fs_real tr = 0;
    int i, bound;
    for (i = 0; i < FS_NX; ++i) tr += REF[i] * x[i];
    out->saturated = 0;
    out->tau_ext = clip(x[TORQUE], &out->saturated);
    out->tau_ext_lo = clip(x[TORQUE] - BAND, &bound);
    out->tau_ext_hi = clip(x[TORQUE] + BAND, &bound);
    out->tau_ref = tr;
    out->friction_sign = sg;
}

void ${PREFIX}_step(${PREFIX}_state *s, fs_real input, double position, ${PREFIX}_out *out)
{
    fs_real xf[FS_NX], y, e, v, sg, fr;
    int i, j;
    /* a bad sample (not finite: x - x is 0 for a finite x only; or beyond the bounds):
     * neither the correction nor the sign's filter sees it, the state is predicted from
     * the last good input */
    if (!(input - input == 0 && position - position == 0 && input <= FS_MAX_INPUT
          && input >= -FS_MAX_INPUT && position <= FS_MAX_POSITION
          && position >= -FS_MAX_POSITION)) {
        emit(s->x, s->sign, out);
        out->skipped = 1;
        predict(s, s->x, s->input, s->fric, s->sign);
        return;
    }
    out->skipped = 0;
${UNWRAP}    if (REBASE && (s->x[0] > REBASE_AT || s->x[0] < -REBASE_AT)) {  /* the base follows */
        fs_real c = s->x[0];
        for (i = 0; i < FS_NX; ++i) s->x[i] -= c * V[i];
        for (i = 0; i < FS_ND; ++i) s->d[i] -= c * DS[i];
        s->base += (double)c;
    }
    y = (fs_real)(position - s->base);
    /* 1. the friction sign from the encoder (causal) */
    v = DB[0] * y + s->d[0];
    for (i = 0; i < FS_ND - 1; ++i) s->d[i] = DB[i + 1] * y + s->d[i + 1] - DA[i + 1] * v;
    s->d[FS_ND - 1] = DB[FS_ND] * y - DA[FS_ND] * v;
    sg = (v > 0) ? (fs_real)1 : ((v < 0) ? (fs_real)-1 : (fs_real)0);
    /* 2. the correction */
    e = y;
    for (j = 0; j < FS_NX; ++j) e -= C[j] * s->x[j];
    for (i = 0; i < FS_NX; ++i) xf[i] = s->x[i] + K[i] * e;
    emit(xf, sg, out);
    /* 3. the prediction */
    fr = -(FC * sg + DFC * (sg < 0 ? -sg : sg)) - OFFSET;
    s->input = input;
    s->sign = sg;
    s->fric = fr;
    predict(s, xf, input, fr, sg);
}
""")


#: The observers' module's functions (``${PREFIX}``, ``${UNWRAP}``, ``${INITS}``: the
#: filters' resets, ``${MOVED}``: their shift with the base, ``${WALK}``: the chain
#: observer's walk, ``${EXT}``: its torque, or 0), after its filters.
OBSERVER_FUNCTIONS = Template("""void ${PREFIX}_obs_init(${PREFIX}_obs_state *s)
{
    int i;
${INITS}
    s->base = s->raw = s->turns = 0.0;
    s->started = 0;
    s->last.velocity = s->last.disturbance = s->last.tau_ref = s->last.tau_ext = 0;
    s->last.saturated = s->last.skipped = 0;
}

void ${PREFIX}_obs_step(${PREFIX}_obs_state *s, fs_real current, double position,
                       ${PREFIX}_obs_out *out)
{
    fs_real y, w, d, sg, tr, th;
    int i;
    /* a bad sample (not finite: x - x is 0 for a finite x only; or beyond the bounds) */
    if (!(current - current == 0 && position - position == 0 && current <= FS_MAX_INPUT
          && current >= -FS_MAX_INPUT && position <= FS_MAX_POSITION
          && position >= -FS_MAX_POSITION)) {
        *out = s->last;
        out->skipped = 1;
        return;
    }
${UNWRAP}    if (position - s->base > ${REBASE_AT} || position - s->base < -${REBASE_AT}) {
        fs_real c = (fs_real)(position - s->base);  /* the position filters' input moves */
${MOVED}        s->base += (double)c;
    }
    y = (fs_real)(position - s->base);
    w = VEL(s->vel, y);
    d = DOB_I(s->dob_i, current) + DOB_W(s->dob_w, w);
    sg = (w > 0) ? (fs_real)1 : ((w < 0) ? (fs_real)-1 : (fs_real)0);
    out->velocity = w;
    out->disturbance = d;
    tr = REF_I(s->ref_i, current) + REF_ONE(s->ref_one, (fs_real)1)
         + REF_D(s->ref_d, d) + REF_W(s->ref_w, w) + REF_S(s->ref_s, sg);
    out->tau_ref = tr;
    th = y;  /* the chain, mass by mass: twist, angle, acceleration, the torque left */
${WALK}    out->saturated = 0;
    out->tau_ext = clip(${EXT}, &out->saturated);
    out->skipped = 0;
    s->last = *out;
    (void)th;
}
""")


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


def export_kalman_c(plant: Plant, design: KalmanDesign, dt: float, *, bandwidth: float,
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
    asym = act.coulomb_asymmetry
    lines = _comment(provenance)
    header = f"""/* flexsense_est.h: the steady-state Kalman filter of a flexible drive, exported by
 * flexsense (dependency-free C99, no malloc, no libm). Generated: do not edit.
 *
{lines}
 *
 * Per sample: flexsense_step(&state, current, position, &out) takes the motor current
 * [A] (the motor torque [N m] for a drive logged in torque) held over the coming sample
 * and the encoder position [rad or m] sampled now (a double: the module keeps its state
 * near a base position, so that fs_real arithmetic never meets a large angle), and gives
 * tau_ext with its +-2 sigma band and tau_ref.
 */
#ifndef FLEXSENSE_EST_H
#define FLEXSENSE_EST_H

#ifndef FS_REAL
#define FS_REAL {real}
#endif
typedef FS_REAL fs_real;

#define FS_NX {nx}
#define FS_ND {nd}
#define FS_WRAP {_literal(wrap, "double")}  /* the position's wrap span (0: none) */
#define FS_DT {_literal(dt, "double")}  /* the sample interval it was designed for [s] */
#define FS_LIMIT {_literal(limit, "double")}  /* |tau_ext| is clipped to it [N m] (0: none) */
#define FS_MAX_INPUT {_literal(max_input, "double")}  /* a larger |input| is a bad sample */
#define FS_MAX_POSITION {_literal(max_position, "double")}  /* a larger |position| is a bad sample */

typedef struct {{
    fs_real x[FS_NX];      /* x[k|k-1], the predicted state, positions less base */
    fs_real d[FS_ND];      /* the friction sign's derivative filter, of position - base */
    double base;           /* the position the state is kept near [rad or m] */
    double raw;            /* the last position as the drive gave it (FS_WRAP) */
    double turns;          /* the wraps counted, as a position */
    int started;
    fs_real input;         /* the last good sample's input, friction sign and friction */
    fs_real sign;
    fs_real fric;
}} {PREFIX}_state;

typedef struct {{
    fs_real tau_ext;       /* the external torque estimate [N m] */
    fs_real tau_ext_lo;    /* its -2 sigma bound */
    fs_real tau_ext_hi;    /* its +2 sigma bound */
    fs_real tau_ref;       /* the reflected torque at the motor [N m] */
    fs_real friction_sign; /* sign of the motor's speed, the friction model's input */
    int saturated;         /* tau_ext was clipped to +-FS_LIMIT (its bounds are too) */
    int skipped;           /* the sample was not finite or beyond FS_MAX_INPUT or
                              FS_MAX_POSITION: not used, the state predicted from the last
                              good input (the outputs are the prediction's) */
}} {PREFIX}_out;

void {PREFIX}_init({PREFIX}_state *s);
void {PREFIX}_reset({PREFIX}_state *s, const fs_real x0[FS_NX]);
void {PREFIX}_step({PREFIX}_state *s, fs_real input, double position, {PREFIX}_out *out);

#endif
"""
    predict = "".join(_array(nm, v, real) for nm, v in (
        ("A", design.a), ("BI", b_i), ("BF", b_fric), ("BS", b_sign)))
    correct = _array("C", design.c[0], real) + _array("K", design.gain[:, 0], real)
    source = f"""/* flexsense_est.c: see flexsense_est.h. Generated by flexsense: do not edit. */
#include "flexsense_est.h"

/* x[k|k] = x[k|k-1] + K (y[k] - C x[k|k-1]): the innovation form, which keeps the bits
 * that (I - K C), close to the identity, would lose in float */
{correct}
/* x[k+1|k] = A x[k|k] + BI i[k] + BF f[k] + BS s[k] */
{predict}
/* tau_ref = REF x[k|k]; tau_ext = x[k|k][TORQUE] +- BAND */
{_array("REF", ref, real)}#define TORQUE {torque}
static const fs_real BAND = {_literal(band, real)};

/* the friction sign's derivative s (w/(s+w))^2, transposed direct form II; DS: its
 * state's share of a constant input (the shift when the base moves) */
{_array("DB", deriv.b, real)}{_array("DA", deriv.a, real)}{_array("DS", tail, real)}
/* the rigid motion (positions through the gears): the state moves along it with the base */
{_array("V", rigid, real)}#define REBASE {int(bool(rigid.any()))}
#define REBASE_AT ((fs_real){REBASE_AT})
/* Coulomb friction: F_c s + dF_c |s| (per direction), the offset */
static const fs_real FC = {_literal(act.coulomb_friction, real)};
static const fs_real DFC = {_literal(asym, real)};
static const fs_real OFFSET = {_literal(act.offset, real)};

{CLIP}
{KALMAN_FUNCTIONS.substitute(PREFIX=PREFIX, UNWRAP=UNWRAP)}"""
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
    lines = _comment(provenance)
    header = f"""/* flexsense_obs.h: the paper's causal disturbance and reflected-torque observers,
 * exported by flexsense (dependency-free C99, no malloc, no libm). Generated: do not edit.
 *
{lines}
 *
 * Per sample: flexsense_obs_step(&state, current, position, &out) takes the motor current
 * [A] held over the coming sample and the encoder position [rad] (a double: the state is
 * kept near a base position) and gives the velocity, the disturbance d and tau_ref.
 */
#ifndef FLEXSENSE_OBS_H
#define FLEXSENSE_OBS_H

#ifndef FS_REAL
#define FS_REAL {real}
#endif
typedef FS_REAL fs_real;

#define FS_WRAP {_literal(wrap, "double")}  /* the position's wrap span (0: none) */
#define FS_DT {_literal(estimator.dt, "double")}  /* the sample interval it was designed for [s] */
#define FS_LIMIT {_literal(limit, "double")}  /* |tau_ext| is clipped to it [N m] (0: none) */
#define FS_MAX_INPUT {_literal(max_input, "double")}  /* a larger |current| is a bad sample */
#define FS_MAX_POSITION {_literal(max_position, "double")}  /* a larger |position| is a bad sample */

typedef struct {{
    fs_real velocity;      /* the motor's speed [rad/s] */
    fs_real disturbance;   /* the disturbance observer's d [N m] (eq. 24) */
    fs_real tau_ref;       /* the reflected torque [N m] (eq. 30) */
    fs_real tau_ext;       /* the external torque [N m] (eq. 33; 0 without the chain) */
    int saturated;         /* tau_ext was clipped to +-FS_LIMIT */
    int skipped;           /* the sample was not finite or beyond FS_MAX_INPUT or
                              FS_MAX_POSITION: not used, the filters held, the last good
                              sample's outputs given again */
}} {PREFIX}_obs_out;

typedef struct {{
{states}
    double base, raw, turns;
    int started;
    {PREFIX}_obs_out last; /* the last good sample's outputs */
}} {PREFIX}_obs_state;

void {PREFIX}_obs_init({PREFIX}_obs_state *s);
void {PREFIX}_obs_step({PREFIX}_obs_state *s, fs_real current, double position,
                       {PREFIX}_obs_out *out);

#endif
"""
    inits = "\n".join(f"    for (i = 0; i < {max(flt.order, 1)}; ++i) s->{nm.lower()}[i] = 0;"
                       for nm, flt in parts)
    functions = OBSERVER_FUNCTIONS.substitute(
        PREFIX=PREFIX, UNWRAP=UNWRAP, INITS=inits, REBASE_AT=REBASE_AT, MOVED=moved, WALK=walk,
        EXT="-tr" if chain else "0")
    source = f"""/* flexsense_obs.c: see flexsense_obs.h. Generated by flexsense: do not edit. */
#include "flexsense_obs.h"

{"".join(t for t, _ in code)}{shifts}
{"".join(b for _, b in code)}{CLIP}
{functions}"""
    return {"flexsense_obs.h": header, "flexsense_obs.c": source}
