"""``flexsense estimate`` end to end: the written estimates against the log's truth,
and the bad inputs of the observer issue (exit 3, one line)."""

import json

import numpy as np
import pytest

from flexsense.io import read_log


@pytest.fixture(scope="module")
def fig4_log(tmp_path_factory):
    from flexsense.cli.main import main
    path = tmp_path_factory.mktemp("est") / "fig4.csv"
    code = main(["simulate", "--plant", "table1", "--signal", "multisine", "--amplitude", "0.01",
                 "--band", "1:5", "--duration", "20", "--fs", "1000", "--loop", "position",
                 "--ext-torque", "3:sine:0.05:2", "--out", str(path)])
    assert code == 0
    return path


# measured NRMSE 0.0067 (zero phase) and 0.247 (causal); bounds +30 % and +20 %
@pytest.mark.parametrize("causal,bound", [(False, 0.0087), (True, 0.30)])
def test_estimate_writes_columns_and_reports_nrmse(cli, fig4_log, tmp_path, causal, bound):
    out = tmp_path / "est.csv"
    args = ["estimate", "--plant", "table1", fig4_log, "--method", "paper", "--json", "--out", out]
    r = cli(*(args + (["--causal"] if causal else [])))
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert doc["schema_version"] == 1 and doc["variant"] == ("causal" if causal else "zero-phase")
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["time", "disturbance", "tau_ref", "theta_1", "theta_2", "theta_3", "tau_ext"]
    # recompute the NRMSE from the written file and the log's truth, independently
    est = np.loadtxt(out, delimiter=",", skiprows=1)
    truth = read_log(fig4_log, truth=True).truth["true_tau_ext_3"]
    win = slice(500, est.shape[0] - 500)
    e = est[win, 6] - truth[win]
    nrmse = np.sqrt(np.mean(e**2) / np.mean(truth[win] ** 2))
    assert doc["nrmse"]["tau_ext"] == pytest.approx(nrmse, rel=1e-9)
    assert nrmse < bound


def test_plant_chain_must_match_log_truth(cli, fig4_log, tmp_path):
    out = tmp_path / "e.csv"
    r = cli("estimate", "--plant", "five-mass", fig4_log, "--out", out)
    assert r.code == 3 and "chain of 3 mass(es), the plant has 5" in r.err
    assert len(r.err.strip().splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize("key,value,needle", [
    ("g_dist", "5000.0", "g_dist: 5000 rad/s is too fast"),
    ("g_ref", "-3.0", "observer.g_ref: must be > 0"),
])
def test_bad_observer_gains(cli, fig4_log, tmp_path, key, value, needle):
    plant = tmp_path / "p.toml"
    plant.write_text("[actuator]\ninertia = 2.09e-5\ntorque_constant = 0.0406\n[chain]\n"
                     "inertias = [5.1529e-4, 5.1529e-4, 6.1927e-4]\nstiffness = 1.2\n"
                     f"damping = 0.004\n[observer]\n{key} = {value}\n")
    out = tmp_path / "e.csv"
    r = cli("estimate", "--plant", plant, fig4_log, "--method", "paper", "--causal", "--out", out)
    assert r.code == 3, r.err
    assert needle in r.err and len(r.err.strip().splitlines()) == 1 and not out.exists()


def test_log_without_position(cli, tmp_path):
    log = tmp_path / "nopos.csv"
    t = np.arange(300) / 1000
    log.write_text("time,current,velocity\n" + "".join(f"{a!r},0.0,1.0\n" for a in t.tolist()))
    r = cli("estimate", "--plant", "table1", log, "--out", tmp_path / "e.csv")
    assert r.code == 3 and "missing required column 'position'" in r.err


def test_unloaded_actuator_plant_is_rejected(cli, fig4_log, tmp_path):
    r = cli("estimate", "--plant", "table1-actuator", fig4_log, "--method", "paper", "--out",
            tmp_path / "e.csv")
    assert r.code == 3 and "needs a [chain]" in r.err


def test_help_shows_the_torque_models_default_intensities_and_units():
    """``estimate --help`` states each torque model's default intensity with its unit,
    from the values the estimators use."""
    import subprocess
    import sys

    from flexsense.observers.torque_model import DEFAULT_INTENSITY, INTENSITY_UNITS

    text = subprocess.run([sys.executable, "-m", "flexsense", "estimate", "--help"],
                          capture_output=True, text=True, check=True).stdout
    flat = "".join(text.split())  # argparse wraps at spaces and hyphens
    for kind, value in DEFAULT_INTENSITY.items():
        assert "".join(f"{kind} {value:g} {INTENSITY_UNITS[kind]}".split()) in flat
