"""Reproduce the paper's Fig. 1: a double-integrated position estimate with the parameter
ratio Γ = k_t/J_m off by 10 % and a 1 mA current-sensor offset, without compensation
(diverges) and with the compensation function of eqs. 47–48 (bounded, with a steady-state
error), as read in :mod:`flexsense.observers.compensation`.

    python examples/fig1_compensation.py [--out fig1_compensation.png]

Needs the ``plot`` extra (matplotlib).
"""

from __future__ import annotations

import argparse

import numpy as np

from flexsense import plots
from flexsense.observers import CompensatedDoubleIntegrator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="fig1_compensation.png")
    args = ap.parse_args()
    plt = plots.require_matplotlib()

    dt = 1e-3
    gamma0 = 0.0406 / 2.09e-5
    t = np.arange(60000) * dt
    theta = 0.5 * (1 - np.cos(2.0 * t)) + 0.2 * np.sin(5.0 * t)
    acc = 2.0 * np.cos(2.0 * t) - 5.0 * np.sin(5.0 * t)
    current = acc / gamma0 + 1e-3 + np.random.default_rng(0).normal(0, 1e-3, t.size)
    current[0] += 1.0 / gamma0 / dt  # the initial velocity θ̇(0) = 1 rad/s
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for axis, lam, title in zip(ax, (0.0, 0.5, 2.0),
                                ("a: no compensation (Λ = 0)", "b: Λ = 0.5 rad/s", "c: Λ = 2 rad/s")):
        est = CompensatedDoubleIntegrator(1.1 * gamma0, lam, dt).run(current)
        axis.plot(t, theta, label="actual θ_m")
        axis.plot(t, est, label="estimate", alpha=0.8)
        axis.set_title(title)
        axis.set_ylabel("rad")
        axis.legend(loc="upper left")
        q = t.size // 4
        err = est - theta
        print(f"Λ = {lam:g} rad/s: error RMS over the last quarter / second quarter = "
              f"{np.sqrt(np.mean(err[-q:] ** 2)) / np.sqrt(np.mean(err[q:2 * q] ** 2)):.2f}")
    ax[-1].set_xlabel("time [s]")
    plots.save_figure(fig, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
