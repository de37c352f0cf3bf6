"""Nanoseconds per ``flexsense_step()`` of the exported C module (issue 18) for the 2-, 3-
and 5-mass presets, double and float, compiled ``-O2``, with the state's size in bytes
and the ratio to Python's ``SteadyStateKalman.step()`` measured in the same run (the
issue's goal: below 1 µs per step for a 3-mass chain in double).

Run: ``python benchmarks/bench_export.py`` (≈ 30 s; needs a C compiler).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from flexsense import SteadyStateKalman, preset
from flexsense.observers import TorqueModel, kalman_design
from flexsense.observers.c_export import export_kalman_c

STEPS = 2_000_000
BENCH = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "flexsense_est.h"
int main(void) {
    flexsense_state s; flexsense_out o; struct timespec a, b; long k; double sum = 0;
    flexsense_init(&s);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < %(steps)d; ++k) {
        double t = 1e-3 * (double)k;
        flexsense_step(&s, (fs_real)(0.1 * (k %% 7) - 0.3), 5.0 * t + 1e-4 * (k %% 13), &o);
        sum += (double)o.tau_ext;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.3f %%zu %%g\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / %(steps)d,
           sizeof(flexsense_state), sum);
    return 0;
}
"""


def _python_ns(plant, design) -> float:
    kf = SteadyStateKalman(plant, design)
    n = 20_000
    t0 = time.perf_counter()
    for k in range(n):
        kf.step(0.1 * (k % 7) - 0.3, 5e-3 * k + 1e-4 * (k % 13), 1.0)
    return (time.perf_counter() - t0) / n * 1e9


def main() -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        print("no C compiler found")
        return
    print("| rig | masses | type | ns per step (C, -O2) | state [bytes] | Python step() [ns] "
          "| ratio |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in ("two-mass", "table1", "five-mass"):
            plant = preset(name)
            design = kalman_design(plant, 1e-3,
                                   model=TorqueModel(kind="double-integrated-random-walk"))
            py = _python_ns(plant, design)
            for real in ("double", "float"):
                for file, text in export_kalman_c(plant, design, 1e-3,
                                                  bandwidth=plant.observer.g_ref,
                                                  real=real).items():
                    (folder / file).write_text(text)
                (folder / "bench.c").write_text(BENCH % {"steps": STEPS})
                subprocess.run([cc, "-std=c99", "-O2", "-o", str(folder / "bench"),
                                str(folder / "bench.c"), str(folder / "flexsense_est.c")],
                               check=True)
                best = min(float(subprocess.run([str(folder / "bench")], capture_output=True,
                                                text=True, check=True).stdout.split()[0])
                           for _ in range(3))
                size = subprocess.run([str(folder / "bench")], capture_output=True, text=True,
                                      check=True).stdout.split()[1]
                print(f"| {name} | {plant.n_masses} | {real} | {best:.1f} | {size} | "
                      f"{py:.0f} | {py / best:.0f}x |")


if __name__ == "__main__":
    main()
