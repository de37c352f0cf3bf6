"""The output guard: an output never replaces an input, another output, a device or a
folder; stale temporary files are removed only when flexsense named them and their writer
is gone. Each case: one line, exit 3, every file in the folder byte for byte as before."""

from __future__ import annotations

import fcntl
import hashlib
import os
import socket
import subprocess
import sys
from pathlib import Path

import casadi as ca
import pytest

from flexsense import log_from_simulation, simulate, write_log, write_plant
from flexsense.excitation import multisine
from flexsense.io.atomic import PART_MARK, atomic_write_text, remove_stale_parts
from flexsense.plant import preset
from flexsense.plant.symbolic import BlockRunner

TABLE1 = preset("table1")


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A 1 s Table I log and the Table I plant as a file."""
    folder = tmp_path_factory.mktemp("guard")
    log = folder / "good.csv"
    write_log(log, log_from_simulation(simulate(TABLE1, multisine(1.0, 1000.0, 0.1, (1.0, 30.0)),
                                                1000.0, seed=3)))
    plant = folder / "plant.toml"
    write_plant(plant, TABLE1)
    return log, plant


@pytest.fixture
def rig(good, tmp_path):
    """A scratch folder with a copy of the log (``log.csv``, also ``cur.csv`` for a join),
    the plant (``p.toml``) and an excitation file (``sig.csv``)."""
    log, plant = good
    for name in ("log.csv", "cur.csv"):
        (tmp_path / name).write_bytes(log.read_bytes())
    (tmp_path / "p.toml").write_bytes(plant.read_bytes())
    (tmp_path / "sig.csv").write_text("time,current\n" + "".join(
        f"{k / 1000:.3f},{0.1 * (-1) ** (k // 50):g}\n" for k in range(500)))
    return tmp_path


def _hashes(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and not p.is_symlink()}


def _refused(cli, folder: Path, argv, want: str) -> None:
    """Exit 3, one line naming ``want``, nothing in ``folder`` changed or added."""
    before = _hashes(folder)
    names = sorted(p.name for p in folder.iterdir())
    r = cli(*argv)
    assert r.code == 3, (r.code, r.err)
    lines = r.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.err, r.err
    assert want in lines[0], lines[0]
    assert _hashes(folder) == before
    assert sorted(p.name for p in folder.iterdir()) == names


CASES = {
    "estimate --out the joined file": (
        lambda d: ("estimate", "--plant", "table1", d / "log.csv", "--join", d / "cur.csv",
                   "--method", "smoother", "--out", d / "cur.csv"),
        "--out is one of the command's inputs"),
    "identify --out the plant": (
        lambda d: ("identify", "actuator", "--plant", d / "p.toml", d / "log.csv", "--out",
                   d / "p.toml"), "--out is one of the command's inputs"),
    "identify --out the second log": (
        lambda d: ("identify", "actuator", "--plant", d / "p.toml", d / "log.csv", "--second",
                   d / "cur.csv", "--added-inertia", "1e-5", "--out", d / "cur.csv"),
        "--out is one of the command's inputs"),
    "frf --out the plant": (
        lambda d: ("frf", "--plant", d / "p.toml", d / "log.csv", "--out", d / "p.toml"),
        "--out is one of the command's inputs"),
    "frf --plot the reference": (
        lambda d: ("frf", "--plant", "table1", d / "log.csv", "--reference", d / "sig.csv",
                   "--plot", d / "sig.csv"), "--plot is one of the command's inputs"),
    "simulate --out the signal": (
        lambda d: ("simulate", "--plant", "table1", "--signal", d / "sig.csv", "--duration",
                   "0.5", "--fs", "1000", "--out", d / "sig.csv"),
        "--out is one of the command's inputs"),
    "excite --out the plant": (
        lambda d: ("excite", "--plant", d / "p.toml", "--kind", "rigid", "--duration", "1",
                   "--fs", "1000", "--amplitude", "1", "--out", d / "p.toml"),
        "--out is one of the command's inputs"),
    "--out and --plot one file": (
        lambda d: ("estimate", "--plant", "table1", d / "log.csv", "--method", "smoother",
                   "--out", d / "x.csv", "--plot", d / "x.csv"),
        "--plot and --out name the same file"),
    "a link to the log as --out": (
        lambda d: (os.symlink(d / "log.csv", d / "link.csv"),
                   ("estimate", "--plant", "table1", d / "log.csv", "--method", "smoother",
                    "--out", d / "link.csv"))[1], "--out is one of the command's inputs"),
    "a hard link to the plant as --out": (
        lambda d: (os.link(d / "p.toml", d / "hard.toml"),
                   ("identify", "actuator", "--plant", d / "p.toml", d / "log.csv", "--out",
                    d / "hard.toml"))[1], "--out is one of the command's inputs"),
    "export into the plant's folder under a module's name": (
        lambda d: (os.replace(d / "p.toml", d / "flexsense_est.h"),
                   ("export", "--plant", d / "flexsense_est.h", "--method", "kalman",
                    "--fs", "1000", "--out", d))[1],
        "flexsense_est.h in --out is one of the command's inputs"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_output_never_replaces_an_input(cli, rig, case):
    argv, want = CASES[case]
    _refused(cli, rig, argv(rig), want)


def test_a_jobs_file_kept_as_the_summary_is_refused(cli, rig):
    out = rig / "out"
    out.mkdir()
    jobs = out / "summary.json"
    jobs.write_text(f'[job.a]\nlog = "{rig / "log.csv"}"\nplant = "table1"\n')
    _refused(cli, rig, ("batch", "--jobs", jobs, "--out", out),
             "summary.json in --out is one of the command's inputs")


def test_a_batch_log_named_as_an_output_is_refused(cli, rig):
    (rig / "a.estimate.csv").write_bytes((rig / "log.csv").read_bytes())
    os.replace(rig / "log.csv", rig / "a.csv")
    _refused(cli, rig, ("batch", rig / "a.csv", rig / "a.estimate.csv", "--plant", "table1",
                        "--out", rig), "a.estimate.csv in --out is one of the command's inputs")


def _fifo(d: Path) -> Path:
    os.mkfifo(d / "node")
    return d / "node"


def _socket(d: Path) -> Path:
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(d / "node"))
    s.close()
    return d / "node"


def _device(d: Path) -> Path:
    if os.geteuid() != 0:
        pytest.skip("only root makes a device node")
    os.mknod(d / "node", 0o666 | 0o020000, os.makedev(1, 3))  # a null device of its own
    return d / "node"


@pytest.mark.parametrize("make, kind", [(_fifo, "a FIFO"), (_socket, "a socket"),
                                        (_device, "a character device")])
def test_a_destination_that_is_no_regular_file_is_refused(cli, rig, make, kind):
    node = make(rig)
    mode = os.lstat(node).st_mode
    _refused(cli, rig, ("estimate", "--plant", "table1", rig / "log.csv", "--method",
                        "smoother", "--out", node), f"is {kind}, expected a regular file")
    assert os.lstat(node).st_mode == mode
    os.symlink(node, rig / "to-node")  # through a link too
    _refused(cli, rig, ("simulate", "--plant", "table1", "--signal", "multisine", "--duration",
                        "0.5", "--fs", "1000", "--out", rig / "to-node"), f"is {kind}")
    assert os.lstat(node).st_mode == mode


def test_a_link_as_out_writes_where_it_points(cli, rig):
    target = rig / "real.csv"
    target.write_text("old")
    os.symlink(target, rig / "link.csv")
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "0.2",
            "--fs", "1000", "--out", rig / "link.csv")
    assert r.code == 0, r.err
    assert (rig / "link.csv").is_symlink() and target.read_text().startswith("time,")


def _part(folder: Path, name: str) -> Path:
    part = folder / f".{name}{PART_MARK}abc12345.part"
    part.write_text("half a file")
    return part


def test_stale_parts_flexsense_named_are_removed_with_a_line_others_kept(cli, rig):
    """A user's ``.x.part`` stays; a part of flexsense's naming left by a dead writer is
    removed and said; one whose writer still holds its lock stays."""
    users = [rig / ".hidden.part", rig / ".x.csv.abc.part"]
    for p in users:
        p.write_text("mine")
    stale = _part(rig, "x.csv")
    other = _part(rig, "y.csv")  # another destination's: not this command's business
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "0.2",
            "--fs", "1000", "--out", rig / "x.csv")
    assert r.code == 0, r.err
    assert f"removed {stale}: left by an interrupted write of {rig / 'x.csv'}" in r.err
    assert not stale.exists() and other.exists() and all(p.read_text() == "mine" for p in users)
    live = _part(rig, "z.csv")
    fd = os.open(live, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        assert remove_stale_parts(rig) == [other]
        assert live.exists()
    finally:
        os.close(fd)


def test_a_batch_removes_only_its_own_stale_parts_and_says_so(cli, rig):
    out = rig / "out"
    out.mkdir()
    users = out / ".hidden.part"
    users.write_text("mine")
    stale = _part(out, "log.estimate.csv")
    r = cli("batch", rig / "log.csv", "--plant", "table1", "--out", out, "--workers", "1",
            "--torque-intensity", "default")
    assert r.code == 0, r.err
    assert f"removed {stale}: left by an interrupted run" in r.err
    assert not stale.exists() and users.read_text() == "mine"


_SLOW_WRITER = """
import sys, time
from flexsense.io.atomic import atomic_write_file
def write(tmp):
    with open(tmp, "w") as f:
        f.write("x" * 1000)
        f.flush()
        print("writing", flush=True)
        time.sleep(60)
atomic_write_file(sys.argv[1], write)
"""


@pytest.mark.parametrize("how", ["kill -9", "SIGHUP"])
def test_an_interrupted_write_leaves_nothing_or_is_cleaned_next_time(cli, rig, how):
    """SIGHUP (as SIGTERM and Ctrl-C) removes the part on the way out; kill -9 cannot, and
    the next write of the same destination removes it, said in a line."""
    dest = rig / "e.csv"
    code = _SLOW_WRITER
    if how == "SIGHUP":
        code = ("import signal\nfrom flexsense.cli.main import _terminated\n"
                "signal.signal(signal.SIGHUP, _terminated)\n" + code)
    proc = subprocess.Popen([sys.executable, "-c", code, str(dest)], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "writing"
    parts = list(rig.glob(f".e.csv{PART_MARK}*.part"))
    assert len(parts) == 1
    assert remove_stale_parts(rig) == []  # its writer is alive: kept
    proc.send_signal(9 if how == "kill -9" else 1)
    proc.wait(10)
    if how == "SIGHUP":
        assert not parts[0].exists() and not dest.exists()
        return
    assert parts[0].exists() and not dest.exists()
    r = cli("simulate", "--plant", "table1", "--signal", "multisine", "--duration", "0.2",
            "--fs", "1000", "--out", dest)
    assert r.code == 0 and f"removed {parts[0]}" in r.err, r.err
    assert not parts[0].exists() and dest.exists()


_BLOCKED_COMMAND = """
import sys, time
import flexsense.cli.simulate as simulate
def run(args):
    print("running", flush=True)
    time.sleep(60)
    return 0
simulate.run = run  # configure() hands the module's run to argparse
from flexsense.cli.main import main
sys.exit(main(sys.argv[1:]))
"""


def test_sighup_ends_a_command_like_sigterm(rig):
    """A command stopped by SIGHUP (its terminal closed) exits 129 with one line."""
    proc = subprocess.Popen([sys.executable, "-c", _BLOCKED_COMMAND, "simulate", "--plant",
                             "table1", "--signal", "multisine", "--duration", "1", "--fs",
                             "1000", "--out", str(rig / "x.csv")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "running"
    proc.send_signal(1)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 129, err
    assert err.strip().splitlines() == ["flexsense simulate: terminated by SIGHUP"]


def test_the_library_writer_refuses_a_device_too(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ValueError, match="is a FIFO, expected a regular file or a new path"):
        atomic_write_text(tmp_path / "fifo", "x")


def test_the_compiled_simulator_writes_nothing_into_the_working_folder(tmp_path, monkeypatch):
    """CasADi's JIT writes its C source into the working folder by default, and an abrupt
    exit leaves it there; the compiled runner puts it in the temporary folder."""
    monkeypatch.chdir(tmp_path)
    x = ca.MX.sym("x", 2)
    runner = BlockRunner(ca.Function("f", [x], [2 * x]), compiled=True)
    if not runner.compiled:
        pytest.skip("no C compiler here: the virtual machine writes nothing")
    assert list(tmp_path.iterdir()) == []
