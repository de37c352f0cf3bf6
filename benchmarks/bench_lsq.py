"""Speed of the constrained least squares (bounds J >= 0, B >= 0, F_c >= 0, offset free).

    python benchmarks/bench_lsq.py [--rows 10000000] [--cvxpy-rows 1000000]

Prints, measured in this run: the flexsense fit (one-pass compression + cvxpy/Clarabel on
the small problem) against forming AᵀA once with numpy on the same arrays; against
handing cvxpy every row (at --cvxpy-rows, where that is still feasible); and
``scipy.optimize.lsq_linear`` with the same bounds, the peer a user would otherwise pick.
"""

from __future__ import annotations

import argparse
import time

import cvxpy as cp
import numpy as np
import scipy.optimize
from timing import best, interleaved

from flexsense.ident import compress, solve_bounded

NAMES = ("inertia", "viscous_friction", "coulomb_friction", "offset")
LOWER = [0.0, 0.0, 0.0, None]


def problem(n, rng):
    acc = rng.normal(0, 300, n)
    vel = np.cumsum(acc) * 1e-3
    a = np.column_stack([acc, vel, np.sign(vel), np.ones(n)])
    b = a @ np.array([2.1e-5, 5e-5, 2e-3, 1e-4]) + rng.normal(0, 4e-5, n)
    return a, b


def fit(a, b):
    return solve_bounded(compress(a, b, NAMES), LOWER).x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rows", type=int, default=10_000_000)
    ap.add_argument("--cvxpy-rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    a, b = problem(args.rows, rng)
    fit(a[:1000], b[:1000])  # build the cvxpy problem once (cached), as a batch job would
    t_ata, t_fit = interleaved(lambda: a.T @ a, lambda: fit(a, b), args.repeat)
    print(f"{args.rows} rows x 4: flexsense fit {t_fit:.3f} s, A^T A once {t_ata:.3f} s, "
          f"ratio {t_fit / t_ata:.2f} (bound 1.5)")
    # what the fit cannot avoid: the other two sufficient statistics, A^T b and b^T b
    t_ata2, t_rest = interleaved(lambda: a.T @ a, lambda: (a.T @ b, b @ b), args.repeat)
    print(f"  floor: (A^T A + A^T b + b^T b) / A^T A = {(t_ata2 + t_rest) / t_ata2:.2f} "
          f"(A^T b and b^T b {t_rest * 1e3:.1f} ms)")
    t_lsq = best(lambda: scipy.optimize.lsq_linear(a, b, bounds=([0, 0, 0, -np.inf], np.inf)), 1)
    print(f"  scipy.optimize.lsq_linear, same bounds: {t_lsq:.3f} s ({t_lsq / t_fit:.1f}x the flexsense fit)")

    m = args.cvxpy_rows
    am, bm = a[:m], b[:m]
    x = cp.Variable(4)
    full = cp.Problem(cp.Minimize(cp.sum_squares(am @ x - bm)), [x[:3] >= 0])
    t0 = time.perf_counter()
    full.solve(solver=cp.CLARABEL)
    t_full = time.perf_counter() - t0
    t_small = best(lambda: fit(am, bm))
    agree = np.max(np.abs(x.value - fit(am, bm)) / np.abs(fit(am, bm)))
    print(f"{m} rows: cvxpy with every row {t_full:.2f} s, flexsense {t_small:.4f} s, "
          f"speed-up {t_full / t_small:.0f}x (bound 100x); max relative difference {agree:.1e}")


if __name__ == "__main__":
    main()
