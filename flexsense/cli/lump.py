"""``flexsense lump``: a plant described element by element, reduced to one whose modes a
log sampled at ``--fs`` can hold (:func:`flexsense.plant.lumping.lump_chain`)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import ConfigError
from ..io import atomic_write_text, load_plant
from ..io.plantfile import plant_to_toml
from ..io.sensors import sensor_targets
from ..plant.lumping import Lumping, lump_chain
from ..plant.parameters import require_chain
from ..records import Finding
from .common import check_outputs, emit_json, positive_float, say

#: A kept mode that moved by more than this share is warned of.
MODE_TOLERANCE = 0.10


def configure(p: argparse.ArgumentParser) -> None:
    """The ``lump`` command's arguments (its parser is made by :mod:`.main`)."""
    p.description = ("Reduce a plant whose chain has modes above what a log can hold (every "
                     "coupling hub and shaft its own mass) to one whose free modes lie at or "
                     "below the Nyquist frequency of --fs: light masses between springs are "
                     "condensed (their inertia shared by the springs' static shape, the springs "
                     "in series) and stiff springs made rigid, the fastest element first. The "
                     "masses and springs that carry the log's sensors and known loads (--keep) "
                     "stay, each in its own units; the motor and the last mass always stay. "
                     "Prints the kept columns' new names; exit 3 when no lumping keeps them.")
    p.add_argument("plant", metavar="PLANT.toml", help="the full plant (TOML file or preset)")
    p.add_argument("--fs", required=True, type=positive_float("--fs"), metavar="HZ",
                   help="the log's sampling rate [Hz]")
    p.add_argument("--keep", default="", metavar="COLUMN,...",
                   help="the log's sensor and load columns whose masses and springs must stay "
                   "(position_j, load_torque_j: mass j; shaft_torque_j: spring j)")
    p.add_argument("--max-mode", type=positive_float("--max-mode"), default=None,
                   metavar="RAD_S", help="the highest free mode allowed [rad/s] (default: the "
                   "Nyquist frequency, pi * fs)")
    p.add_argument("--out", required=True, metavar="LUMPED.toml", help="the plant to write")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(run=run)


def _kept(text: str, n_masses: int) -> tuple[list[str], set[int], set[int]]:
    """The --keep columns, and the masses and springs they name."""
    names = [w.strip() for w in text.split(",") if w.strip()]
    if len(set(names)) != len(names):
        raise ConfigError(f"--keep: a column is named twice in {text!r}")
    targets = sensor_targets(names, n_masses, "--keep")
    masses = {i for kind, i in targets.values() if kind != "shaft_torque"}
    springs = {i for kind, i in targets.values() if kind == "shaft_torque"}
    return names, masses, springs


def renamed(lumping: Lumping, names: list[str]) -> dict[str, str]:
    """Each kept column's name in the lumped plant's numbering.

    Parameters
    ----------
    lumping : Lumping
    names : list of str
        Sensor columns (``position_j``, ``load_torque_j``, ``shaft_torque_j``) of the full
        plant, all kept.

    Returns
    -------
    dict of str to str
    """
    out = {}
    for name in names:
        kind, number = name.rsplit("_", 1)
        i = int(number)
        new = lumping.spring_of(i) if kind == "shaft_torque" else lumping.mass_of(i)
        out[name] = f"{kind}_{new}"
    return out


def columns_option(columns: dict[str, str]) -> str:
    """The ``--columns`` value that reads a log of the full plant for the lumped one.

    Parameters
    ----------
    columns : dict of str to str
        Full name → lumped name (:func:`renamed`).

    Returns
    -------
    str
    """
    return ",".join(f"{new}={old}" for old, new in columns.items() if new != old)


def comments(lumping: Lumping, source: str, fs: float, columns: dict[str, str]) -> str:
    """The lumped file's header: what was done, from what, and how the modes moved."""
    lines = [f"# lumped by `flexsense lump` from {source} for a log at {fs:g} Hz: every free",
             f"# mode at or below {lumping.limit:.6g} rad/s. Light masses between springs were",
             "# condensed (inertia shared by the springs' static shape, springs in series),",
             "# stiff springs made rigid; each lumped mass is in the units of the one it keeps.",
             "# lumped mass <- full masses (share of each one's inertia):"]
    for d, members in enumerate(lumping.masses):
        parts = ", ".join(f"{m}" if share == 1.0 else f"{m} ({share:.3f})"
                          for m, share in members)
        lines.append(f"#   {'motor' if d == 0 else d}: {parts}")
    lines.append("# lumped spring <- full springs in series: " + "; ".join(
        f"{s}: {'+'.join(map(str, group))}" for s, group in enumerate(lumping.springs, 1)))
    lines.append("# free modes [rad/s], lumped (full): " + ", ".join(
        f"{w:.6g}" + (f" ({f:.6g})" if i < len(lumping.modes_full) else "")
        for i, (w, f) in enumerate(zip(lumping.modes_lumped, _padded(lumping)))))
    if columns:
        lines.append("# columns: " + ", ".join(f"{a} -> {b}" for a, b in columns.items()))
        lines.append(f"# a log of the full plant: --columns {columns_option(columns)}")
    return "\n".join(lines) + "\n\n"


def _padded(lumping: Lumping) -> list[float]:
    full = list(lumping.modes_full)
    return full + [math.nan] * (len(lumping.modes_lumped) - len(full))


def _warnings(lumping: Lumping) -> list[Finding]:
    out = []
    for i, (w, f) in enumerate(zip(lumping.modes_lumped, lumping.modes_full), start=1):
        if abs(w / f - 1.0) > MODE_TOLERANCE:
            out.append(Finding("mode_error", f"the lumped plant's mode {i} is {w:.6g} rad/s, "
                               f"the full plant's {f:.6g} ({100 * (w / f - 1):+.1f} %): the "
                               f"kept masses forced a reduction the log can see; keep fewer, "
                               f"or allow faster modes (--max-mode)"))
    return out


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    plant = load_plant(args.plant)
    require_chain(plant, "lumping", name=str(args.plant))
    names, masses, springs = _kept(args.keep, plant.n_masses)
    limit = math.pi * args.fs if args.max_mode is None else args.max_mode
    lumping = lump_chain(plant, limit, keep_masses=masses, keep_springs=springs,
                         name=str(args.plant))
    columns = renamed(lumping, names)
    warnings = _warnings(lumping)
    atomic_write_text(args.out, comments(lumping, str(args.plant), args.fs, columns)
                      + plant_to_toml(lumping.plant))
    for w in warnings:
        say(f"warning: {w}")
    if args.json:
        emit_json("lump", _doc(lumping, columns, warnings))
        return 0
    print(f"{args.plant}: {plant.n_masses} masses -> {lumping.plant.n_masses}, every free mode "
          f"at or below {limit:.6g} rad/s")
    print("  modes       " + ", ".join(f"{w:.6g}" for w in lumping.modes_lumped) + " rad/s")
    for old, new in columns.items():
        print(f"  column      {old} -> {new}")
    if columns:
        print(f"  a log of the full plant reads as one of this with --columns "
              f"{columns_option(columns)}")
    say(f"wrote {args.out}")
    return 0


def _doc(lumping: Lumping, columns: dict[str, str], warnings: list[Finding]
         ) -> dict[str, Any]:
    return {"n_masses": lumping.plant.n_masses, "limit": lumping.limit,
            "masses": [[list(m) for m in members] for members in lumping.masses],
            "springs": [list(s) for s in lumping.springs], "columns": columns,
            "columns_option": columns_option(columns),
            "modes_lumped": lumping.modes_lumped.tolist(),
            "modes_full": lumping.modes_full.tolist(),
            "worst_mode_error": lumping.worst_mode_error, "warnings": warnings}
