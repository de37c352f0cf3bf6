"""The sensor-fault table (issue 33, Deliver 2): each fault at three severities on
simulated logs, through the command line; each case is refused (exit 3 or 4), named by a
``warning:`` line, or its result stays within its bound — anything else is a wrong answer
without a word.

Logs: the Table I motor alone in a position loop at 20 rad/s under a multisine (for
``identify actuator``: J within 2 % of the simulator's), and Table I with 0.05 N·m
sin(2t) on its last mass (for ``estimate``: τ̂_ext's NRMSE within twice the clean log's).
Faults: the current's sign reversed (all of it, its second half, its first tenth); the
current clipped at 90 %, 70 % and 50 % of its peak; the encoder stuck for 10 ms, 100 ms
and 1 s while the motor turns; one encoder glitch of 100 quanta, 1e4 rad and 1e90 rad; the
same log given twice to ``identify actuator`` (as is, shifted by one sample, with
different noise — the last two are different logs, and fine).

Run: ``python benchmarks/bench_sensor_faults.py`` (≈ 1 minute).
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from flexsense import PositionLoop, TorqueProfile, log_from_simulation, multisine, preset, simulate
from flexsense.io import Log, write_log

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_reported import cli  # noqa: E402  (flexsense ARGV --json in-process)

MOTOR, CHAIN = preset("table1-actuator"), preset("table1")
Q = 2 * np.pi / 16384  # the simulator's encoder quantum


def _motor_log(seed: int = 1) -> Log:
    run = simulate(MOTOR, multisine(10.0, 1000.0, 0.3, (2.0, 200.0)), 1000.0, seed=seed,
                   loop=PositionLoop.for_plant(MOTOR, velocity_bias=20.0))
    return log_from_simulation(run)[2500:]


def _chain_log() -> Log:
    run = simulate(CHAIN, multisine(10.0, 1000.0, 0.05, (1.0, 30.0)), 1000.0, seed=2,
                   external=[TorqueProfile(3, "sine", 0.05, 2.0)],
                   loop=PositionLoop.for_plant(CHAIN, velocity_bias=5.0))
    return log_from_simulation(run)[1000:]


def _with(log: Log, **columns: np.ndarray) -> Log:
    return Log(log.time, columns.get("current", log.current),
               columns.get("position", log.position), truth=dict(log.truth))


def _sign(part: slice) -> Callable[[Log], Log]:
    def make(log: Log) -> Log:
        i = log.current.copy()
        i[part] *= -1
        return _with(log, current=i)
    return make


def _clip(share: float) -> Callable[[Log], Log]:
    def make(log: Log) -> Log:
        top = share * np.max(np.abs(log.current))
        return _with(log, current=np.clip(log.current, -top, top))
    return make


def _stuck(seconds: float) -> Callable[[Log], Log]:
    def make(log: Log) -> Log:
        x = log.position.copy()
        a = x.size // 2
        x[a:a + int(seconds * 1000)] = x[a]
        return _with(log, position=x)
    return make


def _glitch(size: float) -> Callable[[Log], Log]:
    def make(log: Log) -> Log:
        x = log.position.copy()
        x[x.size // 3] += size
        return _with(log, position=x)
    return make


FAULTS: dict[str, list[tuple[str, Callable[[Log], Log]]]] = {
    "current sign reversed": [("all of it", _sign(slice(None))),
                              ("its second half", _sign(slice(3500, None))),
                              ("its first tenth", _sign(slice(0, 700)))],
    "current clipped": [("at 90 % of its peak", _clip(0.9)), ("at 70 %", _clip(0.7)),
                        ("at 50 %", _clip(0.5))],
    "encoder stuck": [("10 ms", _stuck(0.01)), ("100 ms", _stuck(0.1)), ("1 s", _stuck(1.0))],
    "encoder glitch": [("100 quanta", _glitch(100 * Q)), ("1e4 rad", _glitch(1e4)),
                       ("1e90 rad", _glitch(1e90))],
}


def verdict(code: int, said: list[str], within: bool) -> str:
    if code in (3, 4):
        return "refused"
    if within:
        return "within its bound" + (f" (said: {', '.join(said)})" if said else "")
    return f"named: {', '.join(said)}" if said else "WRONG, SILENT"


def main() -> None:
    motor, chain = _motor_log(), _chain_log()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        write_log(folder / "chain.csv", chain)
        _, clean, _ = cli("estimate", "--plant", "table1", folder / "chain.csv",
                          "--out", folder / "e.csv")
        bound = 2 * clean["nrmse"]["tau_ext"]
        print(f"bounds: J within 2 %; tau_ext NRMSE within {bound:.4f} (twice the clean log's)\n")
        print("| fault | severity | identify actuator | estimate |\n|---|---|---|---|")
        for fault, severities in FAULTS.items():
            for severity, make in severities:
                write_log(folder / "m.csv", make(motor))
                write_log(folder / "c.csv", make(chain))
                code, doc, said = cli("identify", "actuator", "--plant", "table1-actuator",
                                      folder / "m.csv", "--no-offset", "--out",
                                      folder / "p.toml")
                j = doc["parameters"]["inertia"] / MOTOR.actuator.inertia - 1 if doc else np.nan
                ident = verdict(code, said, abs(j) <= 0.02) + (f", J {j:+.1%}" if doc else "")
                code, doc, said = cli("estimate", "--plant", "table1", folder / "c.csv",
                                      "--out", folder / "e.csv")
                nr = doc["nrmse"]["tau_ext"] if doc else np.nan
                est = verdict(code, said, nr <= bound) + (f", NRMSE {nr:.4f}" if doc else "")
                print(f"| {fault} | {severity} | {ident} | {est} |", flush=True)
        write_log(folder / "m.csv", motor)
        write_log(folder / "m1.csv", Log(motor.time[1:], motor.current[1:], motor.position[1:]))
        write_log(folder / "m2.csv", _motor_log(seed=7))
        for severity, other in (("as is", "m.csv"), ("shifted by a sample", "m1.csv"),
                                ("other noise", "m2.csv")):
            code, doc, said = cli("identify", "actuator", "--plant", "table1-actuator",
                                  folder / "m.csv", folder / other, "--no-offset", "--out",
                                  folder / "p.toml")
            j = doc["parameters"]["inertia"] / MOTOR.actuator.inertia - 1 if doc else np.nan
            print(f"| the log given twice | {severity} | "
                  f"{verdict(code, said, abs(j) <= 0.02)}{f', J {j:+.1%}' if doc else ''} | - |")


if __name__ == "__main__":
    sys.exit(main())
