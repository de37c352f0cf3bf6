"""Sensorless torque control against a contact: the estimate as the only torque feedback,
beside the same controller fed by an ideal torque sensor, on nominal and ±20 %-perturbed
rigs (the controller always uses the nominal model).

    python examples/torque_control.py [--plot PNG]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from flexsense import plots
from flexsense.control import Contact, SensorlessTorqueLoop, TorqueController, simulate_torque_control
from flexsense.plant import Chain, preset

FS = 1000.0
T_STEP = 0.5


def perturbed(plant, k_scale, j_scale):
    ch = plant.chain
    return dataclasses.replace(plant, chain=Chain(tuple(j * j_scale for j in ch.inertias),
                                                   tuple(k * k_scale for k in ch.stiffness),
                                                   ch.damping))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--plot", metavar="PNG", help="write the Table I step responses here")
    args = ap.parse_args()
    contact = Contact(stiffness=5.0, damping=0.01, position=0.0)
    t = np.arange(int(6 * FS)) / FS
    ref = np.where(t >= T_STEP, 0.1, 0.0)
    print("torque step 0.1 N m at the last mass, contact 5 N m/rad; encoder 16384 counts/rev, "
          "1 mA current noise")
    print(f"{'rig':10s} {'k x':>4s} {'J x':>4s} | {'feedback':9s} {'ss error':>9s} "
          f"{'overshoot':>9s} {'settling':>9s}")
    runs = {}
    for rig in ("table1", "five-mass", "two-mass"):
        model = preset(rig)
        loop_gains = TorqueController.for_plant(model)
        for ks, js in ((1.0, 1.0), (0.8, 1.2), (1.2, 0.8), (0.8, 0.8), (1.2, 1.2)):
            truth = perturbed(model, ks, js)
            for sensor in (False, True):
                loop = SensorlessTorqueLoop(model, loop_gains, 1.0 / FS)
                res = simulate_torque_control(truth, loop, contact, ref, FS, sensor=sensor, seed=1)
                f = res.step_figures(T_STEP)
                runs[(rig, ks, js, sensor)] = res
                print(f"{rig:10s} {ks:4.1f} {js:4.1f} | {'sensor' if sensor else 'estimate':9s} "
                      f"{100 * f['steady_state_error']:+8.2f}% {100 * f['overshoot']:8.2f}% "
                      f"{f['settling_time']:8.2f}s")
    if args.plot:
        plt = plots.require_matplotlib()
        fig, ax = plt.subplots(figsize=(9, 4))
        for sensor, style in ((False, "-"), (True, "--")):
            r = runs[("table1", 1.0, 1.0, sensor)]
            label = "ideal sensor" if sensor else "sensorless (estimate)"
            ax.plot(r.time, r.contact_torque, style, label=f"true contact torque, {label}")
        r = runs[("table1", 1.0, 1.0, False)]
        ax.plot(r.time, r.estimate, ":", label="estimate fed back")
        ax.plot(r.time, r.reference, color="black", lw=0.8, label="reference")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("torque at the last mass [N m]")
        ax.legend(fontsize=8)
        plots.save_figure(fig, args.plot)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
