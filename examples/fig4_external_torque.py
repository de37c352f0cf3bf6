"""Reproduce the paper's Fig. 4: a sinusoidal external torque (0.05 N·m) on the last mass
of the Table I rig at 2 and 4 rad/s, closed loop (PD on the motor), encoder 16384
counts/rev, 1 mA current noise, the true parameters. Estimated with the paper's chain,
causal (real-time observers) and zero phase (offline), and compared with the truth.

    python examples/fig4_external_torque.py [--out fig4_external_torque.png]

Needs the ``plot`` extra (matplotlib).
"""

from __future__ import annotations

import argparse

import numpy as np

from flexsense import plots, preset
from flexsense.observers import PaperEstimator, paper_offline
from flexsense.plant import interaction_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="fig4_external_torque.png")
    args = ap.parse_args()
    plt = plots.require_matplotlib()

    plant, fs = preset("table1"), 1000.0
    n = 30000
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    for axis, freq in zip(ax, (2.0, 4.0)):
        res = interaction_run(plant, freq, n_samples=n, fs=fs)
        truth = res.tau_ext[:, 2]
        causal = PaperEstimator(plant, 1 / fs).run(res.current, res.position).tau_ext
        offline = paper_offline(plant, res.current, res.position, 1 / fs).tau_ext
        win = slice(2000, n - 2000)
        for name, est in (("causal", causal), ("zero-phase", offline)):
            e = est[win] - truth[win]
            print(f"{freq:g} rad/s, {name}: NRMSE {np.sqrt(np.mean(e**2) / np.mean(truth[win]**2)):.4f}")
        sl = slice(2000, 12000)
        axis.plot(res.time[sl], truth[sl], label="actual τ_ext,3", lw=2)
        axis.plot(res.time[sl], causal[sl], label="paper, causal", alpha=0.8)
        axis.plot(res.time[sl], offline[sl], "--", label="paper, zero phase")
        axis.set_title(f"external torque at {freq:g} rad/s")
        axis.set_ylabel("N·m")
        axis.legend(loc="upper right")
    ax[-1].set_xlabel("time [s]")
    plots.save_figure(fig, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
