"""DTC and VFE objectives (report eq. 20, 37) against dense evaluation; analytic gradients."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import dense_objectives, smooth_data

from gp_ctc.gp import SparseGP
from gp_ctc.gp.hyper import pack
from gp_ctc.gp.objective import objective_and_grad, objective_and_input_grad, objective_value

__all__: list[str] = []

P2 = {"lengthscales": np.array([0.6, 0.9]), "signal_var": 1.2, "noise_var": 0.05}
RTOL = 1e-8


@pytest.mark.parametrize("kind", ["dtc", "vfe"])
def test_objective_equals_dense_evaluation(kind):
    """objective_value and log_marginal_likelihood equal dense eq. 20 / the VFE bound."""
    X, y = smooth_data(120, 2, 4)
    idx = np.arange(0, 120, 6)
    ref = dict(zip(["dtc", "vfe"], dense_objectives(X, y, X[idx], P2), strict=True))[kind]
    assert objective_value(X, y, X[idx], P2, kind) == pytest.approx(ref, rel=RTOL)
    gp = SparseGP(objective=kind, optimize=False, params=P2).fit(X, y, active=idx)
    assert gp.log_marginal_likelihood() == pytest.approx(ref, rel=RTOL)
    value, _ = objective_and_grad(pack(P2), X, y, X[idx], kind)
    assert value == pytest.approx(ref, rel=RTOL)


@pytest.mark.parametrize("kind", ["dtc", "vfe"])
def test_objective_gradients_match_finite_differences(kind):
    """Analytic gradients of both objectives equal central finite differences."""
    X, y = smooth_data(80, 3, 5)
    Xa = X[:15]
    theta = pack({"lengthscales": np.array([0.8, 1.1, 1.4]), "signal_var": 1.1,
                  "noise_var": 0.07})
    _, grad = objective_and_grad(theta, X, y, Xa, kind)
    h = 1e-5
    fd = np.empty_like(theta)
    for k in range(len(theta)):
        e = np.zeros_like(theta)
        e[k] = h
        fd[k] = (objective_and_grad(theta + e, X, y, Xa, kind)[0]
                 - objective_and_grad(theta - e, X, y, Xa, kind)[0]) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("kind", ["dtc", "vfe"])
def test_the_active_inputs_gradient_matches_finite_differences(kind):
    """The gradient w.r.t. the active inputs (for refining them) equals central finite
    differences of the objective in every coordinate; value and hyperparameter gradient are
    objective_and_grad's."""
    X, y = smooth_data(80, 3, 5)
    Xa = X[:9] + 0.1  # off the data points, as refined inputs are
    theta = pack({"lengthscales": np.array([0.8, 1.1, 1.4]), "signal_var": 1.1,
                  "noise_var": 0.07})
    value, grad, grad_inputs = objective_and_input_grad(theta, X, y, Xa, kind)
    assert (value, grad.tolist()) == (objective_and_grad(theta, X, y, Xa, kind)[0],
                                      objective_and_grad(theta, X, y, Xa, kind)[1].tolist())
    h = 1e-6
    fd = np.empty_like(Xa)
    for i in range(Xa.shape[0]):
        for k in range(Xa.shape[1]):
            e = np.zeros_like(Xa)
            e[i, k] = h
            fd[i, k] = (objective_value(X, y, Xa + e, _params(theta), kind)
                        - objective_value(X, y, Xa - e, _params(theta), kind)) / (2 * h)
    np.testing.assert_allclose(grad_inputs, fd, rtol=1e-6, atol=1e-6)


def _params(theta: np.ndarray) -> dict:
    return {"lengthscales": np.exp(theta[:-2]), "signal_var": float(np.exp(theta[-2])),
            "noise_var": float(np.exp(theta[-1]))}


@pytest.mark.parametrize("kind", ["dtc", "vfe"])
def test_factors_and_gradients_in_blocks_equal_those_formed_whole(kind, monkeypatch):
    """K_uf, V and the gradient's G_uf * K_uf formed in blocks of 64 columns (the last one
    shorter) give the factors, the objective and both gradients of one whole block."""
    from gp_ctc.gp import posterior

    X, y = smooth_data(300, 2, 8)
    Xa = X[::15] + 0.02
    theta = pack(P2)
    whole = posterior.posterior_factors(X, y, Xa, P2), objective_and_input_grad(theta, X, y, Xa, kind)
    monkeypatch.setattr(posterior, "BLOCK_COLUMNS", 64)
    assert len(X) % 64
    blocks = posterior.posterior_factors(X, y, Xa, P2), objective_and_input_grad(theta, X, y, Xa, kind)
    for a, b in zip(whole[0], blocks[0], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)
    (va, ga, ia), (vb, gb, ib) = whole[1], blocks[1]
    assert vb == pytest.approx(va, rel=1e-13)
    np.testing.assert_allclose(gb, ga, rtol=1e-11, atol=1e-12 * np.abs(ga).max())
    np.testing.assert_allclose(ib, ia, rtol=1e-11, atol=1e-12 * np.abs(ia).max())
