"""The encoder's quantum read from files written with few digits (issue 29, Deliver 3).

A quantized position (3 or 0.2 rad/s, a sine and a random walk on top, 20 s at 1 kHz,
from 0 or from 100 rad) for quanta of 4096, 20,000 and 524,288 counts per turn and a
1 µm-like 1e-6, written with 17, 12, 8 and 6 significant digits: the quantum
``dsp.quantum.read_quantum`` reads, as a multiple of the true one. A case is readable
when the rounding at the file's largest value is finer than a quarter of the quantum;
the count of readable cases read more than 1 % off is printed. Then 600 random cases (1000
to 10^6 counts per turn, any start up to 50 rad, 0.05–5 rad/s, 6–17 digits, 2048 rows)
whose last digit at the largest value is finer than an eighth of the quantum, as
``tests/test_encoder_from_log.py`` draws them: how many are read more than 1 % off.

Run: ``python benchmarks/bench_quantum.py`` (≈ 8 s).
"""

from __future__ import annotations

import math

import numpy as np

from flexsense.dsp.quantum import read_quantum

QUANTA = (2 * math.pi / 4096, 2 * math.pi / 20000, 2 * math.pi / (4096 * 128), 1e-6)
MOTIONS = ((0.0, 3.0), (100.0, 3.0), (0.0, 0.2))
DIGITS = (17, 12, 8, 6)


def written(q: float, offset: float, speed: float, digits: int, n: int = 20000
            ) -> np.ndarray:
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(0)
    motion = offset + speed * t + 0.5 * np.sin(7 * t) + np.cumsum(rng.normal(0, 1e-4, n))
    return np.array([float(f"{v:.{digits}g}") for v in q * np.round(motion / q)])


def main() -> None:
    readable = wrong = 0
    print(f"{'quantum':>10s} {'from':>5s} {'rad/s':>5s}  " + "  ".join(f"{d:>2d} digits"
                                                                 for d in DIGITS))
    for q in QUANTA:
        for offset, speed in MOTIONS:
            cells = []
            for digits in DIGITS:
                x = written(q, offset, speed, digits)
                ratio = read_quantum(x, 1e-3).value / q
                top = float(np.abs(x).max())
                unit = 10.0 ** (math.floor(math.log10(top)) - digits + 1) if digits < 15 else 0.0
                if unit < q / 4:
                    readable += 1
                    wrong += abs(ratio - 1) > 0.01
                cells.append(f"{ratio:9.4f}{'' if unit < q / 4 else '*'}")
            print(f"{q:10.3g} {offset:5g} {speed:5g}  " + "  ".join(cells))
    print("* the file's rounding is a quarter of the quantum or coarser: not readable")
    print(f"readable cases read more than 1 % off: {wrong} of {readable}")
    random_cases()


def random_cases(count: int = 600) -> None:
    draw = np.random.default_rng(123)
    tried, off = 0, []
    while tried < count:
        q = 2 * math.pi / int(draw.integers(1000, 1_000_001))
        offset, speed = float(draw.uniform(0, 50)), float(draw.uniform(0.05, 5))
        digits, seed = int(draw.integers(6, 18)), int(draw.integers(0, 1000))
        t = np.arange(2048) * 1e-3
        rng = np.random.default_rng(seed)
        motion = offset + speed * t + 0.2 * np.sin(5 * t) + np.cumsum(rng.normal(0, 1e-4, 2048))
        x = np.array([float(f"{v:.{digits}g}") for v in q * np.round(motion / q)])
        unit = 10.0 ** (math.floor(math.log10(np.abs(x).max())) - digits + 1)
        if not unit < q / 8:
            continue
        tried += 1
        ratio = read_quantum(x, 1e-3).value / q
        if abs(ratio - 1) > 0.01:
            off.append(f"{ratio:.3g} (rounding {unit / q:.3g} of it)")
    print(f"random cases read more than 1 % off: {len(off)} of {tried}: " + ", ".join(off))


if __name__ == "__main__":
    main()
