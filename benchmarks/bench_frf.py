"""The frequency response and the model fitted to it (issue 15, Deliver 1): on simulated
broadband logs of the 2-, 3- and 5-mass rigs in a position loop, the fitted plant's modes
against the true ones (peak picking beside them), from starts at 0.2× and 5× the
stiffness, and the closed-loop-aware estimate (through the reference) against H1 and a
naive ratio of the position's and the current's spectra.

Run: ``python benchmarks/bench_frf.py`` (≈ 1 minute).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from flexsense import PositionLoop, log_from_simulation, multisine, preset, simulate
from flexsense.ident.frf import frequency_response, model_response
from flexsense.ident.frf_fit import fit_frequency_response
from flexsense.plant import modes


def _log(plant):
    top = float(modes(plant).omega[-1])
    current = multisine(40.0, 1000.0, 0.3, (1.0, min(1.3 * top, 600.0)))
    run = simulate(plant, current, 1000.0, seed=1,
                   loop=PositionLoop.for_plant(plant, velocity_bias=20.0))
    return log_from_simulation(run)[3000:], current[3000:]


def _naive(log, frf):
    """|FFT(position) / FFT(current)| on the Welch estimate's bins (no averaging)."""
    n = log.n_samples
    ratio = np.fft.rfft(log.position - np.polyval(np.polyfit(log.time, log.position, 1),
                                                  log.time)) / np.fft.rfft(log.current)
    freq = 2 * np.pi * np.fft.rfftfreq(n, log.dt)
    return np.interp(frf.frequency, freq[1:], np.abs(ratio[1:]))


def main() -> None:
    print("| rig | estimate | mode errors of the fit from 0.2× / 5× k [%] | peak picking "
          "[%] | fit time [s] |")
    print("|---|---|---|---|---|")
    closed = []
    for name in ("two-mass", "table1", "five-mass"):
        plant = preset(name)
        log, current = _log(plant)
        true = modes(plant).omega
        for label, ref in (("H1", None), ("reference", current)):
            frf = frequency_response(log.current, log.position, log.fs, reference=ref)
            errors, times = [], []
            for factor in (0.2, 5.0):
                start = dataclasses.replace(plant, chain=dataclasses.replace(
                    plant.chain, stiffness=tuple(factor * k for k in plant.chain.stiffness)))
                fit = fit_frequency_response(start, {"position": frf}, log.dt)
                errors.append(100 * np.abs(np.array(fit.resonances) / true - 1).max())
                times.append(fit.elapsed)
            picked = [100 * min(abs(p / w - 1) for p in frf.resonances) if frf.resonances
                      else float("nan") for w in true]
            print(f"| {name} | {label} | {errors[0]:.3f} / {errors[1]:.3f} | "
                  f"{', '.join(f'{p:.1f}' for p in picked)} | {max(times):.2f} |")
            good = frf.excited & (frf.frequency < 2 * np.pi * 125)
            model = np.abs(model_response(plant, frf.frequency[good], dt=log.dt))
            closed.append((name, label, float(np.median(np.abs(np.abs(frf.response[good])
                                                               / model - 1)))))
        frf = frequency_response(log.current, log.position, log.fs)
        good = frf.excited & (frf.frequency < 2 * np.pi * 125)
        model = np.abs(model_response(plant, frf.frequency[good], dt=log.dt))
        closed.append((name, "naive ratio", float(np.median(np.abs(_naive(log, frf)[good]
                                                                   / model - 1)))))
    print()
    print("| rig | closed-loop estimate | median magnitude error over the excited bins below "
          "fs/8 [%] |")
    print("|---|---|---|")
    for name, label, error in closed:
        print(f"| {name} | {label} | {100 * error:.2f} |")


if __name__ == "__main__":
    main()
