"""``flexsense report`` opened in a real browser (headless Chromium, Debian's ``chromium``;
``.ci/run`` installs it where it is missing): a batch folder (a chain identification with
its frequency response, an estimate with its band and truth) and a monitor run (trends,
an alarm) on one page. Every figure renders, nothing is fetched, the console stays
clean, the key figures' text is there; a screenshot is saved."""

from __future__ import annotations

import importlib
import json
import re
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

from flexsense import (
    Actuator,
    Plant,
    log_from_simulation,
    multisine,
    simulate,
    write_log,
    write_plant,
)
from flexsense.cli.main import main
from flexsense.plant import preset

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A batch folder (Table I: a chain identification on a broadband log, an estimate of
    a sine on mass 3 on another) and a monitor folder (seven axis logs whose Coulomb
    friction steps up at the sixth)."""
    root = tmp_path_factory.mktemp("report")
    plant = preset("table1")
    u = multisine(8.0, 1000.0, 0.3, (1.0, 200.0))
    torque = np.column_stack([np.zeros((8000, 2)), 0.01 * np.sin(3.0 * np.arange(8000) / 1e3)])
    for name, external in (("ident", 0 * torque), ("load", torque)):
        write_log(root / f"{name}.csv", log_from_simulation(
            simulate(plant, u, 1000.0, seed=1, external=external)))
    (root / "jobs.toml").write_text(
        'plant = "table1"\n[job.ident]\nlog = "ident.csv"\nsteps = ["identify-chain"]\n'
        '[job.ident.identify-chain]\nmethod = "model"\n'
        '[job.load]\nlog = "load.csv"\nsteps = ["estimate"]\n')
    assert main(["batch", "--jobs", str(root / "jobs.toml"), "--out", str(root / "batch"),
                 "--quiet"]) == 0
    axis = Plant(Actuator(2.09e-5, 0.0406, viscous_friction=5e-5, coulomb_friction=0.002))
    write_plant(root / "axis.toml", axis)
    u = multisine(4.0, 1000.0, 0.3, (1.0, 60.0))
    for k in range(7):
        rig = axis if k < 5 else Plant(Actuator(2.09e-5, 0.0406, viscous_friction=5e-5,
                                                coulomb_friction=0.003))
        write_log(root / f"run{k}.csv", log_from_simulation(
            simulate(rig, np.roll(u, 101 * k), 1000.0, seed=k)))
    assert main(["monitor", *(str(root / f"run{k}.csv") for k in range(7)), "--plant",
                 str(root / "axis.toml"), "--baseline", "3", "--out", str(root / "watch"),
                 "--quiet"]) == 0
    assert main(["report", str(root / "batch"), str(root / "watch"), "--out",
                 str(root / "report.html")]) == 0
    return root


def test_the_page_is_self_contained(results):
    """No script, no image, no stylesheet or font fetched: the only URL is SVG's namespace."""
    html = (results / "report.html").read_text()
    assert "<script" not in html and "<img" not in html and "<link" not in html
    assert set(re.findall(r"https?://[^\s\"')]+", html)) == {"http://www.w3.org/2000/svg"}
    assert html.count("<svg") == 3 + 1 + 4  # Bode (3), the torque, four trends


def _png_spread(path: Path) -> float:
    """The standard deviation of a PNG's grey levels (a blank page is 0)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    raw = b"".join(data[i + 8:i + 8 + struct.unpack(">I", data[i:i + 4])[0]]
                   for i in _chunks(data, b"IDAT"))
    rows = np.frombuffer(zlib.decompress(raw), np.uint8)
    return float(rows.astype(float).std()) if rows.size else 0.0


def _chunks(data: bytes, kind: bytes) -> list[int]:
    found, at = [], 8
    while at < len(data):
        length = struct.unpack(">I", data[at:at + 4])[0]
        if data[at + 4:at + 8] == kind:
            found.append(at)
        at += 12 + length
    return found


def test_every_figure_and_table_renders_in_chromium(results, bench):
    browser = bench("browser")
    if browser.browser() is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium; .ci/run installs "
                    "it where it can)")
    shot = results / "report.png"
    page = browser.render(results / "report.html", shot)
    assert page.console_errors == ()
    dom = page.dom
    svgs = re.findall(r"<svg.*?</svg>", dom, re.S)
    assert len(svgs) == 8
    for svg in svgs:  # each figure holds what it draws
        assert re.search(r"<(path|circle|polygon)\b", svg), svg[:200]
    for text in ("Measured frequency response and the model", "coherence", "±2σ", "truth",
                 "Estimated external torque", "identify-actuator.coulomb_friction",
                 "stiffness", "Checks", "Plant file", "Alarms", "Windows", "Batch run"):
        assert text in dom, text
    assert dom.count("<table") >= 6
    assert shot.stat().st_size > 50_000 and _png_spread(shot) > 20.0


@pytest.mark.parametrize(("make", "message"), [
    (lambda d: (d / "x.json").write_text('{"a": 1}'),
     "x.json: expected a flexsense result (kind one of actuator, chain, estimate, batch-job, "
     "batch, monitor), found kind None"),
    (lambda d: (d / "x.json").write_text("not json"),
     "x.json: expected a flexsense JSON result, found text that is not JSON"),
    (lambda d: (d / "x.json").mkdir(),
     "x.json: expected a flexsense results folder (with monitor.json or summary.json), "
     "found neither"),
])
def test_a_result_that_is_not_flexsense_s_is_one_line(tmp_path, cli, make, message):
    make(tmp_path)
    r = cli("report", tmp_path / "x.json", "--out", tmp_path / "r.html")
    assert r.code == 3 and message in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "r.html").exists()


def test_a_report_into_a_folder_that_does_not_exist_is_refused(results, tmp_path, cli):
    r = cli("report", results / "watch", "--out", tmp_path / "nowhere" / "r.html")
    assert r.code == 3 and "nowhere" in r.err and len(r.err.strip().splitlines()) == 1, r.err
    assert not (tmp_path / "nowhere").exists()


def test_a_report_never_replaces_a_result(results, cli):
    """--out on the monitor's own monitor.json: refused, the file unchanged."""
    target = results / "watch" / "monitor.json"
    before = target.read_bytes()
    r = cli("report", results / "watch", "--out", target)
    assert r.code == 3 and "monitor.json" in r.err and target.read_bytes() == before


EMPS = REPO.parent / "shared" / "data" / "emps"


@pytest.mark.slow
def test_the_emps_monitor_report_renders(tmp_path, cli, bench):
    """The EMPS axis over 8 s windows of both its files (``../shared/data/emps``), through
    monitor and report, in Chromium: ten windows, every one ok, four trends, no alarm."""
    if not (EMPS / "DATA_EMPS.mat").is_file():
        pytest.skip(f"the EMPS data are not in {EMPS}")
    browser = bench("browser")
    if browser.browser() is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium)")
    plant = tmp_path / "emps.toml"
    plant.write_text("[actuator]\ninertia = 90.0\ntorque_constant = 35.15065188248547\n")
    assert cli("monitor", "--plant", plant, EMPS / "DATA_EMPS.mat", EMPS / "DATA_EMPS_PULSES.mat",
               "--columns", "time=t,current=vir,position=qm", "--current-timing", "sampled",
               "--window", "8s", "--step", "4s", "--out", tmp_path / "watch",
               "--quiet").code == 0
    assert cli("report", tmp_path / "watch", "--out", tmp_path / "emps.html").code == 0
    page = browser.render(tmp_path / "emps.html", tmp_path / "emps.png")
    assert page.console_errors == ()
    assert len(re.findall(r"<svg", page.dom)) == 4 and "no alarm" in page.dom
    assert page.dom.count('class="ok">ok<') == 10


AALTO = REPO.parent / "shared" / "data" / "aalto"


@pytest.mark.slow
def test_the_thruster_bench_monitor_report_renders(tmp_path, cli, bench):
    """The Aalto bench's first run (``../shared/data/aalto``, written as flexsense files by
    ``examples/aalto_bench.py``): its soft shaft through monitor and report, in Chromium.
    k₃ 33.72 (the upper transducer's regression: 35), the window marked warning by
    fit_variation and frf_agreement, its two trends drawn hollow."""
    if not (AALTO / "Ice_excitation1.csv").is_file():
        pytest.skip(f"the thruster bench's data are not in {AALTO}")
    browser = bench("browser")
    if browser.browser() is None:
        pytest.skip("no Chromium on PATH (Debian: apt-get install chromium)")
    sys.path.insert(0, str(REPO / "examples"))
    try:
        importlib.import_module("aalto_bench").write_bench(tmp_path, AALTO)
    finally:
        sys.path.pop(0)
    (tmp_path / "run1.toml").write_text(
        '[job.run1]\nlog = "sensors1.csv"\njoin = "motor1.csv"\nplant = "bench.toml"\n'
        'steps = ["identify-chain"]\n[job.run1.identify-chain]\nmethod = "model"\n'
        'free = ["stiffness_3", "damping_3"]\noutputs = ["position_3", "shaft_torque_4"]\n')
    r = cli("monitor", "--jobs", tmp_path / "run1.toml", "--out", tmp_path / "watch", "--json",
            "--quiet")
    assert r.code == 0, r.err
    (window,) = json.loads(r.out)["windows"]
    assert window["values"]["identify-chain.stiffness_3"] == pytest.approx(33.72, abs=0.05)
    assert window["status"] == "warning"
    assert [x.split(":")[0] for x in window["reasons"]] == ["fit_variation", "frf_agreement"]
    assert cli("report", tmp_path / "watch", "--out", tmp_path / "aalto.html").code == 0
    page = browser.render(tmp_path / "aalto.html", tmp_path / "aalto.png")
    assert page.console_errors == ()
    assert len(re.findall(r"<svg", page.dom)) == 2
    assert page.dom.count('fill="white"') == 2  # the one window, hollow in both trends
