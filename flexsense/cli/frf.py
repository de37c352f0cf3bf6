"""``flexsense frf``: the measured frequency response of a log, with coherence, and the
plant's over it."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import DataError
from ..ident.frf import PEAK_COHERENCE, frequency_response, model_response
from ..io import load_plant, write_table
from ..io.log import read_signal
from ..pipeline.steps import plant_for_input
from ..plant import modes
from .common import add_log_options, add_plot_option, emit_json, load_plots, read_log_of, say


def configure(p: argparse.ArgumentParser) -> None:
    """The ``frf`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("The frequency response from the motor's input (current or torque) to its "
                     "position, by Welch averaging with coherence, and the plant's response "
                     "over it. In a closed loop give --reference, the excitation the loop "
                     "tracked (a signal file as `excite` writes, on the log's time): the "
                     "estimate is then unbiased by the loop.")
    p.add_argument("--plant", required=True, metavar="P", help="plant TOML file or preset name")
    p.add_argument("log", metavar="LOG.csv")
    p.add_argument("--reference", metavar="SIGNAL.csv", default=None,
                   help="the excitation the loop tracked (columns time, current)")
    p.add_argument("--segment", type=int, default=None, metavar="SAMPLES",
                   help="samples per averaging segment (default: the longest power of two "
                   "giving 8 segments)")
    add_log_options(p)
    add_plot_option(p, "magnitude, phase and coherence, measured and the plant's")
    p.add_argument("--out", metavar="FRF.csv", default=None,
                   help="write frequency, magnitude, phase, coherence and the plant's")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    p.set_defaults(run=run)


def _reference(path: str, time: np.ndarray) -> np.ndarray:
    """The excitation file on the log's time (its own time is the log's from 0)."""
    t, current = read_signal(path)
    rel = time - time[0]
    if rel[-1] > t[-1] + 1e-9 or rel[0] < t[0] - 1e-9:
        raise DataError(f"{path}: the reference covers {t[0]:.6g}..{t[-1]:.6g} s, the log "
                        f"{rel[0]:.6g}..{rel[-1]:.6g} s from its start")
    return np.interp(rel, t, current)


def run(args: argparse.Namespace) -> int:
    plots = load_plots(args.plot)
    plant = load_plant(args.plant)
    log = read_log_of(args, args.log)
    reference = None if args.reference is None else _reference(args.reference, log.time)
    if args.segment is not None and args.segment < 16:
        raise DataError(f"--segment: expected at least 16 samples, found {args.segment}")
    frf = frequency_response(log.current, log.motor_position("the frequency response"),
                             log.fs, reference=reference, segment=args.segment)
    held = log.current_timing == "held"
    model = model_response(plant_for_input(plant, log), frf.frequency,
                           dt=log.dt if held else None)
    good = (frf.coherence > PEAK_COHERENCE) & frf.excited
    ratio = np.abs(frf.response[good]) / np.maximum(np.abs(model[good]), 1e-300)
    phase = np.angle(frf.response[good] / model[good], deg=True)
    magnitude_error = float(np.median(np.abs(ratio - 1))) if good.any() else None
    phase_error = float(np.median(np.abs(phase))) if good.any() else None
    agreement = {"coherent_bins": int(good.sum()), "median_magnitude_error": magnitude_error,
                 "median_phase_error_deg": phase_error}
    if args.out:
        write_table(args.out, {
            "frequency": frf.frequency, "frequency_hz": frf.frequency / (2 * np.pi),
            "magnitude": np.abs(frf.response), "phase_deg": np.angle(frf.response, deg=True),
            "coherence": frf.coherence, "excited": frf.excited.astype(float),
            "model_magnitude": np.abs(model),
            "model_phase_deg": np.angle(model, deg=True)})
    if plots is not None:
        plots.plot_frf(args.plot, frf, model, f"{args.log}: {log.input} to motor position")
    resonances = ({"free": [float(w) for w in modes(plant).omega],
                   "clamped": [float(w) for w in modes(plant, boundary="clamped").omega]}
                  if plant.chain is not None else None)
    if args.json:
        emit_json("frf", {"file": args.log, "method": frf.method, "n_averages": frf.n_averages,
                          "resolution": float(frf.frequency[1] - frf.frequency[0]),
                          "peaks": list(frf.resonances), "dips": list(frf.anti_resonances),
                          "model_modes": resonances, "agreement": agreement,
                          "input": log.input})
    else:
        print(f"frequency response ({frf.method}) of {args.log}: {log.input} to motor position, "
              f"{frf.n_averages} averages, resolution {frf.frequency[1] - frf.frequency[0]:.3g}"
              f" rad/s")
        print(f"  peaks       {', '.join(f'{w:.4g}' for w in frf.resonances) or 'none'} rad/s "
              f"(of |H| w^2, coherence > {PEAK_COHERENCE})")
        print(f"  dips        {', '.join(f'{w:.4g}' for w in frf.anti_resonances) or 'none'} rad/s")
        if resonances is not None:
            print(f"  plant modes free {', '.join(f'{w:.4g}' for w in resonances['free'])}, "
                  f"clamped {', '.join(f'{w:.4g}' for w in resonances['clamped'])} rad/s")
        if magnitude_error is not None and phase_error is not None:
            print(f"  agreement   {100 * magnitude_error:.3g} % in magnitude, {phase_error:.3g} "
                  f"deg in phase (median over {good.sum()} coherent bins)")
        else:
            print(f"  agreement   no bin has a coherence above {PEAK_COHERENCE}: excite more")
    if frf.method == "H1":
        say("note: in a closed loop the current follows the position through the controller, "
            "which biases H1 where the excitation is weak; give --reference (the excitation "
            "the loop tracked) for an estimate the loop does not bias")
    for path in (args.out, args.plot):
        if path:
            say(f"wrote {path}")
    return 0
