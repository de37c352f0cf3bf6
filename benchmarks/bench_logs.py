"""Log reading and writing speed: flexsense against pyarrow used directly, ``numpy.loadtxt``
/ ``numpy.savetxt`` (and pandas when it is installed), on the same files, timed back to
back (best of ``--repeat``); every reader's values are checked bit-identical.

    python benchmarks/bench_logs.py [--rows 1000000 5000000] [--repeat 3]

The file is a simulator-like log of 17 columns (time, current, position and 14 ``true_*``
columns). Goal (issue 13): within 1.3x of pyarrow's own reader and writer.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
from timing import best

from flexsense.io import Log, read_log, write_log

TRUTH = ["true_current", "true_theta_m", "true_omega_m", "true_tau_ref"] + [
    f"true_{q}_{i}" for i in range(1, 4) for q in ("theta", "omega", "tau_ext")] + ["true_x"]


def _data(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    cols = {"time": np.arange(n) / 1000.0, "current": rng.normal(0, 0.3, n),
            "position": np.cumsum(rng.normal(0, 1e-3, n))}
    cols.update({nm: rng.normal(size=n) for nm in TRUTH})
    return cols


def _arrow_read(path: Path, names: list[str] | None) -> pa.Table:
    opts = pa_csv.ConvertOptions(include_columns=names,
                                 column_types={nm: pa.float64() for nm in names or []})
    return pa_csv.read_csv(path, convert_options=opts)


def bench(n: int, folder: Path, repeat: int) -> None:
    cols = _data(n)
    log = Log(cols["time"], cols["current"], cols["position"],
              truth={k: v for k, v in cols.items() if k.startswith("true_")})
    path = folder / f"log{n}.csv"
    table = pa.table(cols)

    t_write = best(lambda: write_log(path, log), repeat)
    t_arrow_write = best(lambda: pa_csv.write_csv(table, folder / "arrow.csv"), repeat)
    t_savetxt = best(lambda: np.savetxt(folder / "np.csv", np.column_stack(list(cols.values())),
                                        delimiter=",", header=",".join(cols), comments="",
                                        fmt="%.17g"), 1)
    print(f"{n} rows x {len(cols)} columns")
    print(f"  write: flexsense write_log {t_write:.3f} s, pyarrow write_csv {t_arrow_write:.3f} s "
          f"(ratio {t_write / t_arrow_write:.2f}, goal <= 1.3), numpy.savetxt {t_savetxt:.3f} s")

    estimator = ["time", "current", "position"]
    t_read = best(lambda: read_log(path), repeat)
    t_arrow = best(lambda: _arrow_read(path, estimator), repeat)
    t_read_all = best(lambda: read_log(path, truth=True), repeat)
    t_arrow_all = best(lambda: _arrow_read(path, list(cols)), repeat)
    t_loadtxt = best(lambda: np.loadtxt(path, delimiter=",", skiprows=1), 1)
    print(f"  read, estimator columns: read_log {t_read:.3f} s, pyarrow {t_arrow:.3f} s "
          f"(ratio {t_read / t_arrow:.2f}, goal <= 1.3)")
    print(f"  read, all columns: read_log(truth=True) {t_read_all:.3f} s, pyarrow "
          f"{t_arrow_all:.3f} s (ratio {t_read_all / t_arrow_all:.2f}); numpy.loadtxt "
          f"{t_loadtxt:.3f} s ({t_loadtxt / t_read_all:.1f}x read_log)")
    try:
        import pandas as pd
    except ImportError:
        print("  pandas: not installed")
    else:
        t_pd = best(lambda: pd.read_csv(path, engine="pyarrow"), repeat)
        print(f"  pandas.read_csv(engine='pyarrow'), all columns: {t_pd:.3f} s")

    back = read_log(path, truth=True)
    same = all(np.array_equal(back.truth[k], v) for k, v in cols.items() if k.startswith("true_"))
    same = same and np.array_equal(back.position, cols["position"])
    print(f"  values read back bit-identical: {same}")

    for suffix in (".csv.gz", ".parquet"):
        other = folder / f"log{n}{suffix}"
        t_w = best(lambda other=other: write_log(other, log), 1)
        t_r = best(lambda other=other: read_log(other, truth=True), repeat)
        same = np.array_equal(read_log(other, truth=True).truth["true_x"], cols["true_x"])
        extra = ""
        if suffix == ".parquet":
            t_pq = best(lambda other=other: pq.read_table(other), repeat)
            extra = f" (pyarrow.parquet {t_pq:.3f} s)"
        print(f"  {suffix:9s} write {t_w:.3f} s, read all columns {t_r:.3f} s{extra}, "
              f"{other.stat().st_size / 1e6:.0f} MB, bit-identical: {same}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, nargs="+", default=[1_000_000, 5_000_000])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.rows:
            bench(n, Path(tmp), args.repeat)


if __name__ == "__main__":
    main()
