"""``flexsense frf``: the measured frequency responses of a log, with coherence, the plant's
over them, and the chain fitted to them."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..errors import DataError, IdentificationError
from ..ident import DEFAULT_FREE, parse_free
from ..ident.agreement import agreement
from ..ident.frf import PEAK_COHERENCE, FrequencyResponse, frequency_response, model_response
from ..ident.frf_fit import MAX_MAGNITUDE_ERROR, FrequencyFit, fit_frequency_response
from ..ident.regressors import QUANTUM_ROWS
from ..io import load_plant, windowed, write_table
from ..io.log import Log, read_signal
from ..pipeline.inputs import plant_for_input
from ..plant import modes
from ..plant.parameters import Plant
from .common import (
    add_log_options,
    add_plot_option,
    add_window_option,
    check_outputs,
    emit_json,
    load_plots,
    read_log_of,
    say,
)


def configure(p: argparse.ArgumentParser) -> None:
    """The ``frf`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("The frequency responses from the motor's input (current or torque) to its "
                     "position and to every chain sensor of the log (position_j, "
                     "shaft_torque_j), by Welch averaging with coherence; the plant's response "
                     "over them; and the chain's stiffness and damping fitted to them "
                     "(resonances and anti-resonances; no good guess needed). In a closed loop "
                     "give --reference, the excitation the loop tracked (a signal file as "
                     "`excite` writes, on the log's time): the estimate is then unbiased by "
                     "the loop.")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("log", metavar="LOG.csv")
    p.add_argument("--reference", metavar="SIGNAL.csv", default=None,
                   help="the excitation the loop tracked (columns time, current)")
    p.add_argument("--segment", type=int, default=None, metavar="SAMPLES",
                   help="samples per averaging segment (default: the longest power of two "
                   "giving 8 segments)")
    p.add_argument("--no-fit", action="store_true",
                   help="do not fit the chain to the responses")
    p.add_argument("--free", default=",".join(DEFAULT_FREE), metavar="NAME,...",
                   help="the chain parameters fitted (as identify chain --method model; "
                   "default %(default)s)")
    p.add_argument("--per-spring", action="store_true",
                   help="fit one value per spring (or mass) of each free parameter")
    add_window_option(p, "use")
    add_log_options(p)
    add_plot_option(p, "magnitude, phase and coherence of the first response, measured, the "
                       "plant's and the fitted")
    p.add_argument("--out", metavar="FRF.csv", default=None,
                   help="write frequency, then per response magnitude, phase, coherence, the "
                   "plant's and the fitted (columns of a chain sensor end in _NAME)")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(run=run)


def _reference(path: str, time: np.ndarray, origin: float) -> np.ndarray:
    """The excitation file on the log's time (its own time is the whole log's from
    ``origin``, its first row before any window)."""
    t, current = read_signal(path)
    rel = time - origin
    if rel[-1] > t[-1] + 1e-9 or rel[0] < t[0] - 1e-9:
        raise DataError(f"{path}: the reference covers {t[0]:.6g}..{t[-1]:.6g} s, the log "
                        f"{rel[0]:.6g}..{rel[-1]:.6g} s from its start")
    return np.asarray(np.interp(rel, t, current))


def _outputs(log: Log) -> dict[str, np.ndarray]:
    """The responses' outputs: the motor's encoder, then every chain sensor of the log."""
    out = {"position": log.position} if log.position is not None else {}
    out.update({name: values for name, values in log.sensors.items()
                if not name.startswith("load_torque_")})
    return out


def _agreement(frf: FrequencyResponse, model: np.ndarray, check: float | None
               ) -> dict[str, Any]:
    """Median magnitude and phase error of a model at each coherent, excited bin's
    frequency (the plot's comparison), beside ``check``: the checks' own measure
    (:func:`flexsense.ident.agreement.agreement`, the figure ``frf_agreement`` and
    ``plant_agreement`` report: the model through the same segments and window, octaves
    weighted alike)."""
    good = (frf.coherence > PEAK_COHERENCE) & frf.excited
    if not good.any():
        return {"coherent_bins": 0, "median_magnitude_error": None,
                "median_phase_error_deg": None, "check_agreement": check}
    ratio = frf.response[good] / np.where(model[good] != 0, model[good], 1e-300)
    return {"coherent_bins": int(good.sum()),
            "median_magnitude_error": float(np.median(np.abs(np.abs(ratio) - 1))),
            "median_phase_error_deg": float(np.median(np.abs(np.angle(ratio, deg=True)))),
            "check_agreement": check}


def _checks(plant: Plant, log: Log, columns: dict[str, np.ndarray]) -> dict[str, float | None]:
    """Each position's agreement by the checks' measure, over the rows the checks read
    (the log's first :data:`flexsense.ident.regressors.QUANTUM_ROWS`); None for a shaft
    torque (the measure is a position's) or where it found too little to compare."""
    m = min(log.n_samples, QUANTUM_ROWS)
    motor = None if log.position is None else log.position[:m]
    return {name: agreement(plant, log.current[:m], y[:m], log.dt,
                            held=log.current_timing == "held", output=name,
                            motor_position=motor) if name.startswith("position") else None
            for name, y in columns.items()}


def _fit(args: argparse.Namespace, plant: Plant, log: Log,
         responses: dict[str, FrequencyResponse], free: tuple[str, ...]
         ) -> tuple[FrequencyFit | None, str | None]:
    """The chain fitted to the responses, or why not."""
    if args.no_fit or plant.chain is None:
        return None, "not asked" if args.no_fit else "the plant has no chain"
    try:
        fit = fit_frequency_response(plant, responses, log.dt,
                                     held=log.current_timing == "held",
                                     free=free, per_spring=args.per_spring)
    except IdentificationError as exc:
        return None, str(exc)
    return fit, None


def _line(values: tuple[float, ...] | list[float]) -> str:
    return ", ".join(f"{w:.4g}" for w in values) or "none"


def _table(responses: dict[str, FrequencyResponse], models: dict[str, np.ndarray],
           fitted: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ``--out`` table: each response measured, the plant's and the fitted."""
    frf0 = next(iter(responses.values()))
    table = {"frequency": frf0.frequency, "frequency_hz": frf0.frequency / (2 * np.pi)}
    for name, frf in responses.items():
        tag = "" if name == "position" else f"_{name}"
        table.update({f"magnitude{tag}": np.abs(frf.response),
                      f"phase_deg{tag}": np.angle(frf.response, deg=True),
                      f"coherence{tag}": frf.coherence,
                      f"excited{tag}": frf.excited.astype(float),
                      f"model_magnitude{tag}": np.abs(models[name]),
                      f"model_phase_deg{tag}": np.angle(models[name], deg=True)})
        if name in fitted:
            table.update({f"fit_magnitude{tag}": np.abs(fitted[name]),
                          f"fit_phase_deg{tag}": np.angle(fitted[name], deg=True)})
    return table


def _fit_doc(fit: FrequencyFit | None) -> dict[str, Any] | None:
    return None if fit is None else {
        "parameters": {k: list(v) for k, v in fit.parameters.items()},
        "modes": {"free": list(fit.resonances), "clamped": list(fit.anti_resonances)},
        "magnitude_error": fit.magnitude_error, "condition_number": fit.condition_number,
        "bins": fit.n_bins, "band": list(fit.band), "status": fit.status,
        "grid_scale": fit.grid_scale, "seconds": fit.elapsed}


def _print_report(source: str, log: Log, responses: dict[str, FrequencyResponse],
                  agreements: dict[str, dict[str, Any]],
                  resonances: dict[str, list[float]] | None, fit: FrequencyFit | None) -> None:
    frf0 = next(iter(responses.values()))
    print(f"frequency response ({frf0.method}) of {source}: {log.input} to "
          f"{', '.join(responses)}, {frf0.n_averages} averages, resolution "
          f"{frf0.frequency[1] - frf0.frequency[0]:.3g} rad/s")
    for name, frf in responses.items():
        agree = agreements[name]
        print(f"  {name}: peaks {_line(frf.resonances)}, dips {_line(frf.anti_resonances)} "
              f"rad/s (of |H| w^2, coherence > {PEAK_COHERENCE})")
        if agree["coherent_bins"]:
            print(f"    plant agrees to {100 * agree['median_magnitude_error']:.3g} % in "
                  f"magnitude, {agree['median_phase_error_deg']:.3g} deg in phase (median "
                  f"over {agree['coherent_bins']} coherent bins)")
        if agree["check_agreement"] is not None:
            print(f"    the checks' measure (frf_agreement, plant_agreement): "
                  f"{100 * agree['check_agreement']:.3g} %")
        else:
            print(f"    no bin has a coherence above {PEAK_COHERENCE}: excite more")
    if resonances is not None:
        print(f"  plant modes free {_line(resonances['free'])}, clamped "
              f"{_line(resonances['clamped'])} rad/s")
    if fit is not None:
        print(f"  fitted ({fit.status}, {fit.n_bins} bins {fit.band[0]:.3g}-"
              f"{fit.band[1]:.3g} rad/s, magnitude error {100 * fit.magnitude_error:.3g} %): "
              + "; ".join(f"{k} {_line(v)}" for k, v in fit.parameters.items()))
        print(f"  fitted modes free {_line(fit.resonances)}, clamped "
              f"{_line(fit.anti_resonances)} rad/s")


def _warn(fit: FrequencyFit | None, why_not: str | None, method: str) -> None:
    if fit is not None and not fit.is_usable:
        say(f"warning: the fit to the frequency response is {fit.status} (condition number "
            f"{fit.condition_number:.3g}): the responses do not determine its parameters; "
            f"excite the resonances")
    elif fit is not None and fit.magnitude_error > MAX_MAGNITUDE_ERROR:
        say(f"warning: the fitted chain misses the measured responses by "
            f"{100 * fit.magnitude_error:.3g} % (median): the plant's structure (its inertias, "
            f"the number of masses) does not describe this log")
    elif fit is None and why_not not in ("not asked", "the plant has no chain"):
        say(f"warning: no fit to the frequency response: {why_not}")
    if method == "H1":
        say("note: in a closed loop the current follows the position through the controller, "
            "which biases H1 where the excitation is weak; give --reference (the excitation "
            "the loop tracked) for an estimate the loop does not bias")


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    plots = load_plots(args.plot)
    plant = load_plant(args.plant)
    free = parse_free(args.free)
    whole = read_log_of(args, args.log)
    log = windowed(whole, args.window)
    reference = (None if args.reference is None
                 else _reference(args.reference, log.time, float(whole.time[0])))
    if args.segment is not None and args.segment < 16:
        raise DataError(f"--segment: expected at least 16 samples, found {args.segment}")
    columns = _outputs(log)
    if not columns:
        raise DataError(f"{args.log}: no position or sensor column to respond; expected "
                        f"position, position_j or shaft_torque_j")
    responses = {name: frequency_response(log.current, y, log.fs, reference=reference,
                                          segment=args.segment,
                                          drifts=name.startswith("position"))
                 for name, y in columns.items()}
    effective = plant_for_input(plant, log)
    dt = log.dt if log.current_timing == "held" else None
    fit, why_not = _fit(args, effective, log, responses, free)
    models = {name: model_response(effective, frf.frequency, dt=dt, output=name)
              for name, frf in responses.items()}
    fitted = ({name: model_response(fit.plant, frf.frequency, dt=dt, output=name)
               for name, frf in responses.items()} if fit is not None else {})
    first = next(iter(responses))
    frf0 = responses[first]
    if args.out:
        write_table(args.out, _table(responses, models, fitted))
    if plots is not None:
        curves = {"plant": models[first]}
        if first in fitted:
            curves["fitted"] = fitted[first]
        plots.plot_frf(args.plot, frf0, curves, f"{args.log}: {log.input} to {first}")
    resonances = ({"free": [float(w) for w in modes(plant).omega],
                   "clamped": [float(w) for w in modes(plant, boundary="clamped").omega]}
                  if plant.chain is not None else None)
    checks = _checks(effective, log, columns)
    agreements = {name: _agreement(frf, models[name], checks[name])
                  for name, frf in responses.items()}
    if args.json:
        per_output = {name: {"peaks": list(frf.resonances), "dips": list(frf.anti_resonances),
                             "agreement": agreements[name],
                             **({"fit_agreement": _agreement(frf, fitted[name], None)}
                                if name in fitted else {})}
                      for name, frf in responses.items()}
        emit_json("frf", {"file": args.log, "method": frf0.method, "n_averages": frf0.n_averages,
                          "resolution": float(frf0.frequency[1] - frf0.frequency[0]),
                          "peaks": list(frf0.resonances), "dips": list(frf0.anti_resonances),
                          "model_modes": resonances, "agreement": agreements[first],
                          "outputs": per_output, "fit": _fit_doc(fit), "fit_not_done": why_not,
                          "input": log.input})
    else:
        _print_report(args.log, log, responses, agreements, resonances, fit)
    _warn(fit, why_not, frf0.method)
    for path in (args.out, args.plot):
        if path:
            say(f"wrote {path}")
    return 0
