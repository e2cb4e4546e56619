"""Online updates (report eq. 27-28) against batch fits and dense computations; options."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from gp_reference import dense_kernel, smooth_data

from gp_ctc.gp import OnlineOptions, SparseGP, online, online_state
from gp_ctc.gp.linalg import CholeskyError
from gp_ctc.gp.online import active_deletion_scores
from gp_ctc.gp.posterior import build_posterior, predict_posterior

__all__: list[str] = []

P2 = {"lengthscales": np.array([0.5, 0.5]), "signal_var": 1.0, "noise_var": 0.01}


def _compare_to_scratch(gp, Xs, rtol=1e-8):
    """Online predictor equals the posterior rebuilt from its window and active set."""
    Xw, yw = gp.window_
    ref = build_posterior(Xw, yw, gp.active_X_, gp.params_)
    m_ref, v_ref = predict_posterior(ref, Xs)
    mean, std = gp.predict(Xs, return_std=True)
    np.testing.assert_allclose(mean, m_ref, rtol=rtol, atol=1e-10)
    np.testing.assert_allclose(std**2, v_ref, rtol=rtol, atol=1e-10)
    np.testing.assert_allclose(gp.posterior_.LA, ref.LA, rtol=1e-7, atol=1e-9)


def _dense_deletion_scores(Xw, yw, Xa, ya, p):
    """Eq. 28 from scratch with dense matrices: ``|(y_i - mu(x_i)) alpha_i|`` with
    ``alpha = (s2 K_I + K_IW K_WI)^-1 K_IW y_W`` and ``mu(x_i) = (K_I alpha)_i``."""
    ls, sf2, sn2 = p["lengthscales"], p["signal_var"], p["noise_var"]
    Kuu, Kuf = dense_kernel(Xa, Xa, ls, sf2), dense_kernel(Xa, Xw, ls, sf2)
    alpha = np.linalg.solve(sn2 * Kuu + Kuf @ Kuf.T, Kuf @ yw)
    return np.abs((ya - Kuu @ alpha) * alpha)


@pytest.mark.parametrize("fitted_first", [False, True])
def test_online_predictions_equal_a_batch_fit_on_the_same_active_set(fitted_first):
    """With a window holding every point, the online model (insertions and deletions under the
    budget, from scratch or after a fit) predicts what a batch fit on all the data with its
    final active set and the same fixed hyperparameters predicts, and has its objective."""
    X, y = smooth_data(600, 2, 13)
    gp = SparseGP(n_active=25, optimize=False, params=P2,
                  online=OnlineOptions(window=600, refactor_every=0))
    start = 200 if fitted_first else 0
    if fitted_first:
        gp.fit(X[:start], y[:start])
    inserted = sum(gp.update(X[i], y[i]) for i in range(start, 600))
    assert inserted > 40 and len(gp.active_) == 25 and gp.n_updates_ == 600 - start
    batch = SparseGP(optimize=False, params=P2).fit(X, y, active=gp.active_)
    Xs = smooth_data(50, 2, 14)[0]
    for a, b in zip(gp.predict(Xs, return_std=True), batch.predict(Xs, return_std=True),
                    strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)  # values O(1)
    assert gp.log_marginal_likelihood() == pytest.approx(batch.log_marginal_likelihood(),
                                                         rel=1e-10)


def test_deletion_scores_equal_a_dense_computation():
    """The incremental eq.-28 scores of the online state equal the dense formula on its window
    and active set (after evictions: active points may have left the window)."""
    X, y = smooth_data(900, 2, 15)
    gp = SparseGP(n_active=20, params=P2, online=OnlineOptions(window=300, refactor_every=0))
    for i in range(900):
        gp.update(X[i], y[i])
    st = gp.state().online
    assert st.jitter == 0.0
    Xw, yw = gp.window_
    np.testing.assert_allclose(active_deletion_scores(st),
                               _dense_deletion_scores(Xw, yw, st.Xa, st.ya, P2), rtol=1e-8)


def test_deletion_removes_the_point_with_the_smallest_dense_score():
    """Every deletion under the budget removes the active point (the new one included) with the
    smallest eq.-28 score computed from scratch on all points seen."""
    X, y = smooth_data(500, 2, 12)
    budget = 12
    gp = SparseGP(n_active=budget, params=P2, online=OnlineOptions(window=500, refactor_every=0))
    checked = 0
    for i in range(500):
        before = set(gp.active_.tolist()) if i else set()
        if not gp.update(X[i], y[i]) or len(before) < budget:
            continue
        candidates = np.array(sorted(before | {i}))
        removed = set(candidates.tolist()) - set(gp.active_.tolist())
        scores = _dense_deletion_scores(X[: i + 1], y[: i + 1], X[candidates], y[candidates], P2)
        first, second = np.sort(scores)[:2]
        if second - first < 1e-6 * second:  # a near tie: either choice is right
            continue
        assert removed == {int(candidates[np.argmin(scores)])}
        checked += 1
    assert checked >= 20


def test_online_from_scratch_equals_batch_on_window():
    """Many updates (insertions, deletions, window evictions) equal a from-scratch fit."""
    X, y = smooth_data(1700, 2, 0)
    gp = SparseGP(n_active=25, params=P2, online=OnlineOptions(window=300, refactor_every=0))
    inserted = sum(gp.update(X[i], y[i]) for i in range(len(y)))
    assert inserted > 40  # so that many deletions happened under the budget of 25
    assert len(gp.active_) == 25
    assert len(gp.window_[1]) == 300
    _compare_to_scratch(gp, smooth_data(40, 2, 1)[0])


def test_update_after_fit_continues_from_fitted_state():
    """A fitted model updates online over its last window of data and stays exact."""
    X, y = smooth_data(800, 2, 2)
    gp = SparseGP(n_active=20, optimize=False, params=P2,
                  online=OnlineOptions(window=200, refactor_every=0))
    gp.fit(X[:500], y[:500])
    np.testing.assert_array_equal(gp.window_[0], X[300:500])
    for i in range(500, 800):
        gp.update(X[i], y[i])
    assert len(gp.active_) <= 20
    assert gp.active_.max() < 800
    _compare_to_scratch(gp, smooth_data(40, 2, 3)[0])


def test_insertion_threshold_controls_insertions():
    """A huge threshold inserts only the first point; zero threshold inserts (almost) all."""
    X, y = smooth_data(200, 2, 4)
    lazy = SparseGP(n_active=50, params=P2, online=OnlineOptions(insert_threshold=1e9))
    eager = SparseGP(n_active=500, params=P2, online=OnlineOptions(insert_threshold=0.0))
    n_lazy = sum(lazy.update(X[i], y[i]) for i in range(200))
    n_eager = sum(eager.update(X[i], y[i]) for i in range(200))
    assert n_lazy == 1
    assert n_eager > 150


def test_near_duplicates_are_not_inserted():
    """A point whose conditional prior variance is below min_cond_var is refused, whatever its
    error; with a zero floor the same point is inserted."""
    strict = SparseGP(params=P2, online=OnlineOptions(insert_threshold=0.0))
    loose = SparseGP(params=P2, online=OnlineOptions(insert_threshold=0.0, min_cond_var=0.0))
    for gp in (strict, loose):
        gp.update(np.zeros(2), 0.0)
    assert not strict.update(np.array([1e-6, 0.0]), 5.0)  # conditional variance ~ 4e-12
    assert loose.update(np.array([1e-6, 0.0]), 5.0)


def test_novelty_inserts_a_well_predicted_point_far_from_the_active_set():
    """A point the mean already fits is inserted only when novelty is on and it is far away."""
    plain = SparseGP(n_active=10, params=P2, online=OnlineOptions(insert_threshold=1e9))
    novel = SparseGP(n_active=10, params=P2,
                     online=OnlineOptions(insert_threshold=1e9, novelty_threshold=0.5))
    for gp in (plain, novel):
        gp.update(np.zeros(2), 0.0)  # first point always inserted
    far = np.array([3.0, 3.0])  # prior mean 0 there equals the target: zero error
    assert not plain.update(far, 0.0)
    assert novel.update(far, 0.0)
    assert not novel.update(far + 1e-3, 0.0)  # close to an active point: not novel


def test_online_without_params_initialises_and_learns():
    """Online from nothing (no params, no fit) initialises itself and predicts sensibly."""
    X, y = smooth_data(400, 2, 5, noise=0.05)
    gp = SparseGP(n_active=30, online=OnlineOptions(window=300, reoptimize_every=200,
                                                    min_auto_points=50))
    for i in range(49):
        gp.update(X[i], y[i])
    assert gp.state().auto_params  # still on the unit-scale defaults
    for i in range(49, 400):
        gp.update(X[i], y[i])
    assert not gp.state().auto_params
    Xs, ys = smooth_data(200, 2, 6, noise=0.0)
    mean, std = gp.predict(Xs, return_std=True)
    assert np.all(np.isfinite(std))
    assert np.mean((mean - ys) ** 2) / np.var(ys) < 0.2
    assert np.isfinite(gp.log_marginal_likelihood())


def test_periodic_reoptimisation_and_refactorisation_keep_state_consistent():
    """After re-optimisation/refactorisation periods the state equals a from-scratch fit."""
    X, y = smooth_data(700, 2, 7)
    gp = SparseGP(n_active=15, params=P2, online=OnlineOptions(
        window=150, reoptimize_every=250, refactor_every=100))
    for i in range(700):
        gp.update(X[i], y[i])
    assert gp.params_["signal_var"] != P2["signal_var"]  # re-optimised
    _compare_to_scratch(gp, smooth_data(30, 2, 8)[0])


def test_param_bounds_hold_during_online_reoptimisation():
    """Re-optimised hyperparameters stay inside user bounds."""
    X, y = smooth_data(400, 2, 3)
    bounds = {"lengthscales": (2.0, 5.0), "signal_var": (0.5, 2.0), "noise_var": (0.05, 0.1)}
    gp = SparseGP(n_active=15, param_bounds=bounds,
                  online=OnlineOptions(reoptimize_every=50, window=200)).fit(X, y)
    for i in range(120):
        gp.update(X[i], y[i])
    p = gp.params_
    assert np.all((p["lengthscales"] >= 2.0 - 1e-9) & (p["lengthscales"] <= 5.0 + 1e-9))
    assert 0.5 - 1e-9 <= p["signal_var"] <= 2.0 + 1e-9
    assert 0.05 - 1e-9 <= p["noise_var"] <= 0.1 + 1e-9


def test_prediction_of_empty_online_model_is_the_prior():
    """predict_one on a params-only model that has seen one point is the prior far from it."""
    gp = SparseGP(params=P2)
    gp.update(np.zeros(2), 0.5)
    mean, std = gp.predict_one(np.array([5.0, 5.0]))
    assert abs(mean) < 1e-6 and abs(std - 1.0) < 1e-6


def test_ill_conditioned_insertions_need_no_rebuild_and_stay_exact(monkeypatch):
    """With a huge signal variance and long lengthscales (A = L M L^T far beyond double
    precision) insertions still happen, each appends a row to L_M without any refactorisation,
    and the model stays the batch posterior of its window."""
    calls = []
    work = online.refactor_work
    monkeypatch.setattr(online, "refactor_work", lambda *a, **k: calls.append(1) or work(*a, **k))
    X, y = smooth_data(1500, 3, 9)
    p = {"lengthscales": np.array([15.0, 40.0, 900.0]), "signal_var": 1e4, "noise_var": 0.02}
    gp = SparseGP(n_active=20, params=p, online=OnlineOptions(window=400, refactor_every=0))
    inserted = sum(gp.update(X[i], y[i]) for i in range(len(y)))
    assert inserted >= 10 and not calls
    Xw, yw = gp.window_
    ref = build_posterior(Xw, yw, gp.active_X_, gp.params_)
    Xs = smooth_data(30, 3, 10)[0]
    np.testing.assert_allclose(gp.predict(Xs), predict_posterior(ref, Xs, False)[0], rtol=1e-5,
                               atol=1e-5)


def test_a_refactorisation_in_chunks_equals_the_whole_one_and_fails_without_a_trace():
    """refactor_work in chunks of window points gives refactor's state to rounding, writes the
    state only in its last stage (the model before it is untouched), and a factorisation that
    fails there leaves the state as it was."""
    X, y = smooth_data(300, 2, 3)
    gp = SparseGP(n_active=15, params=P2, optimize=False, online=OnlineOptions(window=120))
    for i in range(300):
        gp.update(X[i], y[i])
    st = gp._online
    new = {"lengthscales": np.array([0.7, 0.4]), "signal_var": 1.3, "noise_var": 0.02}
    whole = copy.deepcopy(st)
    online_state.refactor(whole, new)
    before = copy.deepcopy(st)
    work = online_state.refactor_work(st, new, chunk=25)
    stages = 0
    for _ in work:
        stages += 1
        np.testing.assert_array_equal(st.LM, before.LM)  # not written yet
        assert st.signal_var == before.signal_var
    assert stages == 2 + -(-120 // 25) + 2  # K_I's factor, Kbuf, the chunks, M's factor, commit
    for name in ("L", "LM", "b", "alpha", "Kbuf"):
        np.testing.assert_allclose(getattr(st, name), getattr(whole, name), rtol=1e-10, atol=1e-12)
    assert st.signal_var == 1.3 and st.noise_var == 0.02
    bad = copy.deepcopy(before)
    with pytest.raises(CholeskyError):
        online_state.drain(online_state.refactor_work(bad, {**new, "signal_var": float("nan")}, chunk=25))
    for name in ("L", "LM", "b", "alpha", "Kbuf", "lengthscales"):
        np.testing.assert_array_equal(getattr(bad, name), getattr(before, name))
    assert bad.signal_var == before.signal_var


def test_start_online_sets_up_the_state_and_changes_no_result():
    """start_online(d) before the first update gives the models of updates alone (it moves
    the set-up out of the first update); a second call changes nothing; a wrong size is an
    InputError naming both sizes."""
    from gp_ctc.errors import InputError

    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, (60, 2))
    y = np.sin(X[:, 0]) + 0.1 * rng.standard_normal(60)
    params = {"lengthscales": np.array([0.8, 1.2]), "signal_var": 1.0, "noise_var": 0.01}
    plain, started = SparseGP(n_active=10, params=params), SparseGP(n_active=10, params=params)
    started.start_online(2)
    started.start_online(2)
    with pytest.raises(InputError, match="inputs of size 3, the model has 2"):
        started.start_online(3)
    for x, t in zip(X, y, strict=True):
        plain.update(x, t)
        started.update(x, t)
    Xs = rng.uniform(-2, 2, (20, 2))
    for a, b in zip(plain.predict(Xs, return_std=True), started.predict(Xs, return_std=True),
                    strict=True):
        np.testing.assert_array_equal(a, b)
