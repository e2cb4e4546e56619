"""PP posterior and objectives against dense references; objective gradients vs finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import dense_exact, dense_kernel, dense_objectives, dense_pp, smooth_data

from gp_ctc.gp import SparseGP
from gp_ctc.gp.hyper import pack
from gp_ctc.gp.objective import objective_and_grad, objective_value

P2 = {"lengthscales": np.array([0.6, 0.9]), "signal_var": 1.2, "noise_var": 0.05}
RTOL = 1e-8


def _check_conditioning(X, p):
    """The references are only meaningful on well-conditioned problems."""
    assert np.linalg.cond(dense_kernel(X, X, p["lengthscales"], p["signal_var"])) < 1e7


def test_all_active_equals_exact_gp():
    """With every point active, mean and latent variance equal a dense exact GP."""
    X, y = smooth_data(40, 2, 0)
    Xs, _ = smooth_data(25, 2, 1)
    _check_conditioning(X, P2)
    gp = SparseGP(n_active=None, optimize=False, params=P2).fit(X, y)
    mean, std = gp.predict(Xs, return_std=True)
    m_ref, v_ref = dense_exact(X, y, Xs, P2)
    np.testing.assert_allclose(mean, m_ref, rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(std**2, v_ref, rtol=1e-7, atol=1e-10)


def test_random_active_equals_dense_pp_formulas():
    """With a random active set, mean and variance equal the naive dense PP formulas."""
    X, y = smooth_data(150, 2, 2)
    Xs, _ = smooth_data(30, 2, 3)
    idx = np.random.default_rng(0).choice(150, 25, replace=False)
    _check_conditioning(X[idx], P2)
    gp = SparseGP(optimize=False, params=P2).fit(X, y, active=idx)
    mean, std = gp.predict(Xs, return_std=True)
    m_ref, v_ref = dense_pp(X, y, X[idx], Xs, P2)
    np.testing.assert_allclose(mean, m_ref, rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(std**2, v_ref, rtol=RTOL, atol=1e-12)
    np.testing.assert_array_equal(gp.active_, idx)


@pytest.mark.parametrize("kind", ["dtc", "vfe"])
def test_objective_equals_dense_evaluation(kind):
    """objective_value and log_marginal_likelihood equal dense eq. 20 / the VFE bound."""
    X, y = smooth_data(120, 2, 4)
    idx = np.arange(0, 120, 6)
    ref = dict(zip(["dtc", "vfe"], dense_objectives(X, y, X[idx], P2), strict=True))[kind]
    assert objective_value(X, y, X[idx], P2, kind) == pytest.approx(ref, rel=RTOL)
    gp = SparseGP(objective=kind, optimize=False, params=P2).fit(X, y, active=idx)
    assert gp.log_marginal_likelihood() == pytest.approx(ref, rel=RTOL)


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


def test_predict_one_agrees_with_predict():
    """The single-point fast path returns the batch prediction to rounding error."""
    X, y = smooth_data(200, 2, 6)
    gp = SparseGP(n_active=20, optimize=False, params=P2).fit(X, y)
    Xs, _ = smooth_data(10, 2, 7)
    mean, std = gp.predict(Xs, return_std=True)
    one = np.array([gp.predict_one(x) for x in Xs])
    np.testing.assert_allclose(one[:, 0], mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(one[:, 1], std, rtol=1e-7, atol=1e-10)
    assert isinstance(gp.predict_one(Xs[0])[0], float)


def test_optimisation_improves_objective_and_keeps_noise_floor():
    """EM fitting raises the objective above its start and keeps noise_var above the floor."""
    X, y = smooth_data(300, 2, 8, noise=0.0)
    start = SparseGP(n_active=15, optimize=False).fit(X, y)
    gp = SparseGP(n_active=15).fit(X, y)
    assert gp.log_marginal_likelihood() > start.log_marginal_likelihood()
    assert gp.params_["noise_var"] >= 1e-6 * np.var(y) * (1 - 1e-9)
    assert set(gp.params_) == {"lengthscales", "signal_var", "noise_var"}
    assert gp.params_["lengthscales"].shape == (2,)


def test_fixed_params_and_given_active_set_do_not_move():
    """With optimize=False, params and a given active set, nothing is changed by fit."""
    X, y = smooth_data(100, 2, 9)
    idx = np.array([5, 3, 17, 40])
    gp = SparseGP(optimize=False, params=P2).fit(X, y, active=idx)
    np.testing.assert_array_equal(gp.active_, idx)
    np.testing.assert_array_equal(gp.params_["lengthscales"], P2["lengthscales"])
    assert gp.params_["noise_var"] == P2["noise_var"]


def test_predict_one_after_update_agrees_in_both_modes():
    """After an update, predict_one (solve mode, then inverse mode) equals predict."""
    X, y = smooth_data(200, 2, 10)
    gp = SparseGP(n_active=20, optimize=False, params=P2, window=100).fit(X, y)
    gp.update(X[3] + 0.05, 1.5)
    Xs, _ = smooth_data(8, 2, 11)
    mean, std = gp.predict(Xs, return_std=True)
    one = np.array([gp.predict_one(x) for x in Xs])  # first calls solve, later ones invert
    assert gp._cache.P is not None
    np.testing.assert_allclose(one[:, 0], mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(one[:, 1], std, rtol=1e-7, atol=1e-10)
