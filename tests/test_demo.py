"""``flexsense demo``: the pipeline's figures against the simulator's truth."""

import json

import pytest


@pytest.mark.slow
def test_demo_identifies_and_estimates(cli, tmp_path):
    r = cli("demo", "--json", "--out", tmp_path / "demo")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    bounds = {"inertia J_m": 1, "viscous friction B_m": 5, "Coulomb friction F_c": 10,
              "stiffness k": 0.5, "damping c": 5}
    for name, bound in bounds.items():
        assert abs(doc["parameters"][name]["error_percent"]) < bound, name
    nr = doc["nrmse_tau_ext"]
    assert nr["RTS smoother"] < 0.05
    assert nr["Kalman filter"] < 0.08
    assert nr["paper, zero phase"] < 0.3
    written = {p.name for p in (tmp_path / "demo").iterdir()}
    assert {"experiment1_actuator.csv", "experiment2_chain.csv", "interaction.csv",
            "nominal.toml", "identified.toml", "identify_actuator.json", "identify_chain.json",
            "summary.json"} <= written
    assert not any(name.endswith(".part") for name in written)
    ident = (tmp_path / "demo" / "identified.toml").read_text()
    assert "stiffness" in ident


def test_demo_out_must_be_a_folder(cli, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = cli("demo", "--out", f)
    assert r.code == 3 and "not a folder" in r.err
