"""``flexsense demo``: the pipeline's figures against the simulator's truth."""

import json

import pytest


@pytest.mark.slow
def test_demo_identifies_and_estimates(cli, tmp_path):
    r = cli("demo", "--json", "--out", tmp_path / "demo")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    # |error| [%] measured on the demo's seeded run: J 0.032, B 0.005, F_c 0.022, k 0.039,
    # c 0.069 on the machine that wrote this test; on another (AMD EPYC, the same code and
    # packages, and the old code alike) J 0.024, B 0.133, F_c 0.768, k 0.027, c 0.143, and
    # over seeds 1-8 there J ≤ 0.030, B ≤ 0.139, F_c ≤ 0.795, k ≤ 0.044, c ≤ 0.149: the
    # D-optimal design (IPOPT, then the crest-factor phases) lands on another excitation,
    # and the actuator's friction follows it. Bounds: the larger of the two, plus half
    bounds = {"inertia J_m": 0.048, "viscous friction B_m": 0.21, "Coulomb friction F_c": 1.2,
              "stiffness k": 0.066, "damping c": 0.22}
    for name, bound in bounds.items():
        assert abs(doc["parameters"][name]["error_percent"]) < bound, name
    nr = doc["nrmse_tau_ext"]  # measured 0.00117, 0.0284, 0.0068; bounds +50 %, +25 %, +25 %
    # (on the other machine 0.00137, 0.0135, 0.0068)
    assert nr["RTS smoother"] < 0.0018
    assert nr["Kalman filter"] < 0.036
    assert nr["paper, zero phase"] < 0.0085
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
