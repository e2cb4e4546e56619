"""Online updates: equal to a from-scratch fit on the same window and active set; budgets."""

from __future__ import annotations

import numpy as np
from gp_reference import smooth_data

from gp_ctc.gp import SparseGP, online
from gp_ctc.gp.online import refactor as _refactor
from gp_ctc.gp.online import state_posterior
from gp_ctc.gp.posterior import build_posterior, predict_posterior

P2 = {"lengthscales": np.array([0.5, 0.5]), "signal_var": 1.0, "noise_var": 0.01}


def _compare_to_scratch(gp, Xs, rtol=1e-8):
    """Online predictor equals the posterior rebuilt from its window and active set."""
    st = gp._online
    Xw, yw = gp._window_data()
    ref = build_posterior(Xw, yw, st.Xa, gp.params_)
    m_ref, v_ref = predict_posterior(ref, Xs)
    m_on, v_on = predict_posterior(state_posterior(st), Xs)
    np.testing.assert_allclose(m_on, m_ref, rtol=rtol, atol=1e-10)
    np.testing.assert_allclose(v_on, v_ref, rtol=rtol, atol=1e-10)
    np.testing.assert_allclose(st.LA, ref.LA, rtol=1e-7, atol=1e-9)


def test_online_from_scratch_equals_batch_on_window():
    """Many updates (insertions, deletions, window evictions) equal a from-scratch fit."""
    X, y = smooth_data(1700, 2, 0)
    gp = SparseGP(n_active=25, params=P2, window=300, refactor_every=0)
    inserted = sum(gp.update(X[i], y[i]) for i in range(len(y)))
    assert inserted > 40  # so that many deletions happened under the budget of 25
    assert len(gp.active_) == 25
    assert gp._online.count == 300
    _compare_to_scratch(gp, smooth_data(40, 2, 1)[0])


def test_update_after_fit_continues_from_fitted_state():
    """A fitted model updates online over its last window of data and stays exact."""
    X, y = smooth_data(800, 2, 2)
    gp = SparseGP(n_active=20, optimize=False, params=P2, window=200, refactor_every=0)
    gp.fit(X[:500], y[:500])
    for i in range(500, 800):
        gp.update(X[i], y[i])
    assert len(gp.active_) <= 20
    assert gp.active_.max() < 800
    _compare_to_scratch(gp, smooth_data(40, 2, 3)[0])


def test_insertion_threshold_controls_insertions():
    """A huge threshold inserts only the first point; zero threshold inserts (almost) all."""
    X, y = smooth_data(200, 2, 4)
    lazy = SparseGP(n_active=50, params=P2, insert_threshold=1e9)
    eager = SparseGP(n_active=500, params=P2, insert_threshold=0.0)
    n_lazy = sum(lazy.update(X[i], y[i]) for i in range(200))
    n_eager = sum(eager.update(X[i], y[i]) for i in range(200))
    assert n_lazy == 1
    assert n_eager > 150


def test_online_without_params_initialises_and_learns():
    """Online from nothing (no params, no fit) initialises itself and predicts sensibly."""
    X, y = smooth_data(400, 2, 5, noise=0.05)
    gp = SparseGP(n_active=30, window=300, reoptimize_every=200, min_auto_points=50)
    for i in range(400):
        gp.update(X[i], y[i])
    assert not gp._auto_params
    Xs, ys = smooth_data(200, 2, 6, noise=0.0)
    mean, std = gp.predict(Xs, return_std=True)
    assert np.all(np.isfinite(std))
    assert np.mean((mean - ys) ** 2) / np.var(ys) < 0.2
    assert np.isfinite(gp.log_marginal_likelihood())


def test_periodic_reoptimisation_and_refactorisation_keep_state_consistent():
    """After re-optimisation/refactorisation periods the state equals a from-scratch fit."""
    X, y = smooth_data(700, 2, 7)
    gp = SparseGP(n_active=15, params=P2, window=150, reoptimize_every=250, refactor_every=100,
                  maxiter=20)
    for i in range(700):
        gp.update(X[i], y[i])
    _compare_to_scratch(gp, smooth_data(30, 2, 8)[0])


def test_prediction_of_empty_online_model_is_the_prior():
    """predict_one on a params-only model that has seen one point is finite; prior before."""
    gp = SparseGP(params=P2)
    gp.update(np.zeros(2), 0.5)
    mean, std = gp.predict_one(np.array([5.0, 5.0]))
    assert abs(mean) < 1e-6 and abs(std - 1.0) < 1e-6


def test_ill_conditioned_insertions_fall_back_to_a_stable_rebuild(monkeypatch):
    """With huge signal variance / long lengthscales insertions still happen and stay exact."""
    calls = []
    monkeypatch.setattr(online, "refactor", lambda st, p=None: calls.append(1) or
                        _refactor(st, p))
    X, y = smooth_data(1500, 3, 9)
    p = {"lengthscales": np.array([15.0, 40.0, 900.0]), "signal_var": 1e4, "noise_var": 0.02}
    gp = SparseGP(n_active=20, params=p, window=400, refactor_every=0)
    inserted = sum(gp.update(X[i], y[i]) for i in range(len(y)))
    assert inserted >= 10 and calls  # the fallback rebuild was exercised
    st = gp._online
    Xw, yw = gp._window_data()
    ref = build_posterior(Xw, yw, st.Xa, gp.params_)
    Xs = smooth_data(30, 3, 10)[0]
    np.testing.assert_allclose(predict_posterior(state_posterior(st), Xs, False)[0],
                               predict_posterior(ref, Xs, False)[0], rtol=1e-5, atol=1e-5)
