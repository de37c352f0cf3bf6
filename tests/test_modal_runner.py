"""The output-error fit's modal runner (issue 19) against the sample-by-sample CasADi
recursion it replaced (:func:`chain_outputs`, the oracle here): the same outputs and
Jacobian, in modal form and as the blocked scan, and the same identification."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from flexsense import PositionLoop, identify_chain_model, log_from_simulation, multisine, preset, simulate
from flexsense.ident import modal_runner
from flexsense.ident.anchored import Layout, chain_outputs, interpolated
from flexsense.ident.levenberg import Residuals, levenberg_marquardt, residuals_of
from flexsense.ident.modal_runner import ChainRunner
from flexsense.ident.unknowns import families_for, free_elements, parse_free
from flexsense.plant import starting_guess


def _case(name: str, ground: bool, substeps: int):
    plant = preset(name)
    chain = plant.chain
    if ground:
        chain = dataclasses.replace(chain, ground_damping=(2e-4,) * chain.n)
        plant = dataclasses.replace(plant, chain=chain)
    free = ("stiffness", "damping") + (("ground_damping",) if ground else ())
    families = families_for(plant, chain, free_elements(parse_free(free), chain.n, 0, True))
    n = 5000
    rng = np.random.default_rng(2)
    acc = np.convolve(rng.standard_normal(n + 1), np.ones(7) / 7, "same") * 50.0
    torques = (chain.n,)
    inputs = [acc] + ([np.cumsum(acc) * 1e-3] if ground else []) + [np.sin(1e-2 * np.arange(n + 1))]
    u = np.vstack([interpolated(s, substeps) for s in inputs])
    layout = Layout(True, (chain.n,), (1,), torques, ground, substeps)
    q = 0.1 * rng.standard_normal(sum(f.size for f in families))
    x0 = 1e-3 * rng.standard_normal(2 * chain.n)
    return chain, families, n, layout, q, x0, u


@pytest.mark.parametrize("name, ground, substeps", [
    ("table1", False, 1), ("table1", True, 2), ("five-mass", True, 1), ("two-mass", False, 3),
])
def test_the_modal_runner_is_the_exact_recursion(name, ground, substeps):
    """Outputs and every column of the Jacobian (per-spring stiffness, damping and ground
    damping, the initial state) against CasADi's mapaccum: measured below 5e-12 of each
    column's range on every case; asserted 1e-10."""
    chain, families, n, layout, q, x0, u = _case(name, ground, substeps)
    y_ref, j_ref = (np.asarray(a) for a in chain_outputs(chain, 1e-3, n, families, layout)(q, x0, u))
    runner = ChainRunner(chain, 1e-3, families, layout)
    y, jac = runner.outputs_and_jacobian(q, x0, u)
    assert runner.runs == {"modal": 1 + len(q), "blocked scan": 0}
    assert np.max(np.abs(y - y_ref)) / np.max(np.abs(y_ref)) < 1e-10
    scale = np.max(np.abs(j_ref), axis=0)
    assert np.all(np.max(np.abs(jac - j_ref), axis=0) <= 1e-10 * scale)
    assert np.max(np.abs(runner.outputs(q, x0, u) - y_ref)) / np.max(np.abs(y_ref)) < 1e-10


@pytest.mark.parametrize("name, ground, substeps", [("table1", True, 1), ("five-mass", False, 2)])
def test_an_ill_conditioned_basis_runs_the_blocked_scan(monkeypatch, name, ground, substeps):
    """Above MAX_BASIS_CONDITION the runner scans instead (every run counted), with
    CasADi's numbers: measured below 3e-13 of each column's range; asserted 1e-10."""
    chain, families, n, layout, q, x0, u = _case(name, ground, substeps)
    monkeypatch.setattr(modal_runner, "MAX_BASIS_CONDITION", 0.0)
    runner = ChainRunner(chain, 1e-3, families, layout)
    y, jac = runner.outputs_and_jacobian(q, x0, u)
    y_ref, j_ref = (np.asarray(a) for a in chain_outputs(chain, 1e-3, n, families, layout)(q, x0, u))
    assert np.max(np.abs(y - y_ref)) / np.max(np.abs(y_ref)) < 1e-10
    assert np.all(np.max(np.abs(jac - j_ref), axis=0) <= 1e-10 * np.max(np.abs(j_ref), axis=0))
    assert runner.runs["modal"] == 0 and runner.runner == "blocked scan"


class _CasadiRunner:
    """The fit's simulation as it was before issue 19: CasADi's mapaccum over the log,
    its Jacobian built for the log's length."""

    runner = "CasADi"

    def __init__(self, chain, dt, families, layout):
        self._args = (chain, dt, families)
        self._layout = layout
        self.runs = {"modal": 0, "blocked scan": 0}

    def _fn(self, u, jacobian):
        return chain_outputs(*self._args[:2], u.shape[1], self._args[2], self._layout,
                             jacobian=jacobian)

    def outputs(self, q, x0, u):
        return np.asarray(self._fn(u, False)(q, x0, u))

    def outputs_and_jacobian(self, q, x0, u):
        y, jac = self._fn(u, True)(q, x0, u)
        return np.asarray(y), np.asarray(jac)

    def output_chunks(self, q, x0, inputs):
        yield self.outputs(q, x0, np.concatenate(list(inputs), axis=1))

    def chunks(self, q, x0, inputs):
        y, jac = self.outputs_and_jacobian(q, x0, np.concatenate(list(inputs), axis=1))
        yield 0, y, jac.reshape(y.shape[0], y.shape[1], -1)


def test_the_identification_is_the_one_the_casadi_recursion_gave(monkeypatch):
    """identify_chain_model on a broadband Table I log (5 s) with the modal runner, the
    blocked scan forced, and the CasADi recursion it replaced: k and c equal to 1e-9
    relative (measured 2e-13 and 5e-14 at 100 k samples, 2e-14 at 5 k), and the note says
    which recursion ran; k within 2e-3 of the truth (measured 1.0e-3)."""
    from flexsense.ident import model

    true = preset("table1")
    loop = PositionLoop.for_plant(true, velocity_bias=80.0)
    log = log_from_simulation(simulate(true, multisine(8.0, 1000.0, 0.3, (1.0, 300.0)), 1000.0,
                                       loop=loop, seed=1))[3000:]
    fast = identify_chain_model(starting_guess(true), log)
    with monkeypatch.context() as m:
        m.setattr(modal_runner, "MAX_BASIS_CONDITION", 0.0)
        scan = identify_chain_model(starting_guess(true), log)
    with monkeypatch.context() as m:
        m.setattr(model, "ChainRunner", _CasadiRunner)
        old = identify_chain_model(starting_guess(true), log)
    for name in ("stiffness", "damping"):
        for other in (scan, old):
            a, b = fast.parameters[name][0], other.parameters[name][0]
            assert abs(a / b - 1) < 1e-9, (name, a, b)
    assert any(note.code == "runner" and "by the modal recursion" in note.message
               for note in fast.notes)
    assert any(note.code == "runner" and "by the blocked scan recursion" in note.message
               for note in scan.notes)
    assert abs(fast.parameters["stiffness"][0] / 1.2 - 1) < 2e-3


def test_the_runner_in_chunks_is_the_runner_in_one_piece():
    """The fit holds one chunk at a time: chunks of 777 samples, every recursion's state
    carried, give the one-piece outputs and Jacobian to 1e-12 of their range."""
    chain, families, n, layout, q, x0, u = _case("five-mass", True, 1)
    runner = ChainRunner(chain, 1e-3, families, layout)
    y_all, j_all = runner.outputs_and_jacobian(q, x0, u)
    j_all = j_all.reshape(y_all.shape[0], n, -1)
    parts = list(runner.chunks(q, x0, (u[:, a:a + 777] for a in range(0, n, 777))))
    assert [a for a, _, _ in parts] == list(range(0, n, 777))
    y = np.concatenate([p[1] for p in parts], axis=1)
    jac = np.concatenate([p[2] for p in parts], axis=1)
    assert np.max(np.abs(y - y_all)) <= 1e-12 * np.max(np.abs(y_all))
    assert np.all(np.max(np.abs(jac - j_all), axis=(0, 1)) <= 1e-12 * np.max(np.abs(j_all), axis=(0, 1)))


def test_the_residuals_gathered_in_chunks_are_the_whole_arrays():
    """TSQR over chunks: the weighted R factor's RᵀR is JᵀJ, Jᵀr and rᵀr the whole
    arrays' (1e-12 relative)."""
    from flexsense.ident.levenberg import ResidualChunks, residuals_of

    rng = np.random.default_rng(5)
    raw, jac = rng.standard_normal((2, 5000)), rng.standard_normal((2, 5000, 6))
    chunks = ResidualChunks(2, 6)
    for a in range(0, 5000, 1234):
        chunks.add(raw[:, a:a + 1234], jac[:, a:a + 1234])
    got, whole = chunks.result(), residuals_of(raw, jac)
    w = np.array([0.7, 2.0])
    wj = (jac * w[:, None, None]).reshape(-1, 6)
    h, g, c = got.normal_equations(w)
    np.testing.assert_allclose(h, wj.T @ wj, rtol=1e-12, atol=1e-12 * np.abs(wj.T @ wj).max())
    np.testing.assert_allclose(g, wj.T @ (raw * w[:, None]).ravel(), rtol=1e-12)
    assert c == pytest.approx(float(np.sum((raw * w[:, None]) ** 2)), rel=1e-12)
    np.testing.assert_allclose(whole.normal_equations(w)[0], h, rtol=1e-12,
                               atol=1e-12 * np.abs(h).max())


def test_a_trial_step_that_overflows_is_refused_not_taken():
    """A residual that is finite only at the start (its simulation overflows elsewhere):
    every trial step's cost is NaN, none is taken — the fit stalls where it started, with
    no floating-point warning — and on a well-posed one the same fit converges."""
    target = np.array([1.0, -2.0])

    def evaluate(z: np.ndarray) -> Residuals:
        with np.errstate(invalid="ignore"):
            raw = (z - target)[None, :] + (np.nan if np.any(z != 0) else 0.0)
        return residuals_of(raw, np.eye(2)[None, :, :])

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        z, status, iterations = levenberg_marquardt(evaluate, np.zeros(2), np.ones(1), 2, 1,
                                                    None, 0)
    assert status == "stalled" and iterations == 0 and np.array_equal(z, np.zeros(2))

    def quadratic(z: np.ndarray) -> Residuals:
        return residuals_of((z - target)[None, :], np.eye(2)[None, :, :])

    z, status, _ = levenberg_marquardt(quadratic, np.zeros(2), np.ones(1), 2, 1, None, 0)
    assert status == "converged" and np.allclose(z, target, atol=1e-6)
