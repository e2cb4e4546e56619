"""MeanStack and MultiOutputSparseGP.predict_mean_point: the control law's mean, against batch
prediction, through online updates of one output at a time."""

from __future__ import annotations

import numpy as np
from gp_reference import smooth_data

from gp_ctc.gp import MultiOutputSparseGP, OnlineOptions, SparseGP
from gp_ctc.gp.means import MeanStack

__all__: list[str] = []


def _params(d: int, scale: float) -> dict:
    return {"lengthscales": np.linspace(0.5, 1.5, d) * scale, "signal_var": 1.3 * scale,
            "noise_var": 0.02}


def test_stack_of_posteriors_of_different_sizes_equals_their_means():
    """Three posteriors with 0, 5 and 20 active points and their own hyperparameters: the
    stacked means equal each model's batch prediction."""
    X, y = smooth_data(300, 3, 1)
    gps = [SparseGP(n_active=m, optimize=False, params=_params(3, s)).fit(X, y)
           for m, s in ((5, 1.0), (20, 0.7))]
    empty = SparseGP(params=_params(3, 1.0))
    empty.update(X[0], y[0])  # one point, params-only: an active set of one
    models = [empty, *gps]
    stack = MeanStack([g.mean_terms_ for g in models])
    Xs = smooth_data(20, 3, 2)[0]
    got = np.array([stack(x) for x in Xs])
    want = np.column_stack([g.predict(Xs) for g in models])
    np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12)


def test_refresh_follows_an_output_that_grows_past_the_stack():
    """An output refreshed after online updates that take it beyond the stack's width (the
    padding grows) predicts what the updated model does; the other output is untouched."""
    X, y = smooth_data(400, 2, 3)
    small = SparseGP(n_active=30, optimize=False, params=_params(2, 1.0),
                     online=OnlineOptions(window=200, insert_threshold=0.0))
    small.update(X[0], y[0])
    other = SparseGP(n_active=10, optimize=False, params=_params(2, 0.8)).fit(X, -y)
    stack = MeanStack([small.mean_terms_, other.mean_terms_])
    for i in range(1, 200):
        small.update(X[i], y[i])
    assert len(small.mean_terms_[3]) > 10  # wider than the stack was built
    stack.refresh(0, *small.mean_terms_)
    Xs = smooth_data(15, 2, 4)[0]
    got = np.array([stack(x) for x in Xs])
    np.testing.assert_allclose(got[:, 0], small.predict(Xs), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got[:, 1], other.predict(Xs), rtol=1e-10, atol=1e-12)


def test_multi_output_mean_point_tracks_staged_updates_of_one_output():
    """predict_mean_point after each stage of one output's update (the control loop's view)
    equals the batch prediction of every output."""
    X, Y = smooth_data(300, 2, 5)
    Y = np.column_stack([Y, np.sin(X[:, 0])])
    model = MultiOutputSparseGP(n_active=15, optimize=False, params=_params(2, 1.0),
                                online=OnlineOptions(window=100)).fit(X[:200], Y[:200])
    x = smooth_data(1, 2, 6)[0][0]
    for i in range(200, 240):
        k = i % 2
        model.update_output(k, X[i], Y[i, k], finish=False)
        while True:
            want = np.array([g.predict(x[None, :])[0] for g in model.models_])
            np.testing.assert_allclose(model.predict_mean_point(x), want, rtol=1e-10, atol=1e-12)
            if not model.output_pending(k):
                break
            model.finish_output(k, 1)
