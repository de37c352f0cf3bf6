"""Timing helpers shared by the benchmark scripts (run as ``python benchmarks/NAME.py``).

The machines are shared and noisy: a claim is a ratio of two timings taken in the same
run, each the best of several repetitions, and where two are compared they are timed back
to back in every repetition so that both see the same load.
"""

from __future__ import annotations

import time
from collections.abc import Callable


def best(fn: Callable[[], object], repeat: int = 3) -> float:
    """Best wall time of ``repeat`` calls of ``fn`` [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def interleaved(f: Callable[[], object], g: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Best times of ``f`` and ``g``, timed back to back in each repetition [s]."""
    tf, tg = [], []
    for _ in range(repeat):
        tf.append(best(f, 1))
        tg.append(best(g, 1))
    return min(tf), min(tg)
