"""Excitation design: time to design a 60 s, 1 kHz, 50-harmonic D-optimal excitation, and
the predicted standard deviations against a plain multisine of the same peak.

    python benchmarks/bench_excite.py

For the actuator experiment it also prints the ceiling of that gain: the smallest standard
deviation *any* current with ``|i| <= i_max`` could give each parameter on its own (the
others known), from the bound on its regressor over N samples of torque noise σ:
``|sign θ̇| = 1`` (F_c, offset), ``|θ̇| <= k_t i_max / B_m`` (B_m) and
``|θ̈| <= 2 k_t i_max / J_m`` (J_m) give ``std >= σ / (√N · max|regressor|)``.
"""

from __future__ import annotations

import math
import time

from flexsense import preset
from flexsense.excitation import optimal_excitation, rigid_excitation


def main() -> None:
    for plant, kind in (("table1-actuator", "actuator"), ("table1", "chain"), ("five-mass", "chain")):
        t0 = time.perf_counter()
        _, d = optimal_excitation(preset(plant), kind, 60.0, 1000.0, 1.0, n_harmonics=50)
        elapsed = time.perf_counter() - t0
        ps = d.predicted_std
        names = [k for k in ps if not k.startswith("plain:") and k != "design_time"]
        gains = ", ".join(f"{k} {ps['plain:' + k] / ps[k]:.2f}x" for k in names)
        print(f"{plant:16s} {kind:8s} design {elapsed:5.2f} s (target 5 s); plain/optimal std: {gains}")
        if kind == "actuator":
            act = preset(plant).actuator
            sigma, root_n, force = act.torque_constant * 1e-3, math.sqrt(60.0 * 1000.0), act.torque_constant
            floor = {"inertia": sigma * act.inertia / (2 * force * root_n),
                     "viscous_friction": sigma * act.viscous_friction / (force * root_n),
                     "coulomb_friction": sigma / root_n, "offset": sigma / root_n}
            print("    ceiling of that gain for any |i| <= i_max: " + ", ".join(
                f"{k} {ps['plain:' + k] / floor[k]:.2f}x" for k in names))
    for method in ("fourier", "notch", "ZV", "ZVD", "EI"):
        t0 = time.perf_counter()
        _, d = rigid_excitation(preset("five-mass"), 60.0, 1000.0, 1.0, method=method)
        worst = max(d.resonance_energy_db.values())
        print(f"rigid five-mass {method:8s} {time.perf_counter() - t0:5.2f} s, worst energy within "
              f"±10 % of a resonance {worst:7.1f} dB (bound -40), crest factor {d.crest_factor:.2f}")


if __name__ == "__main__":
    main()
