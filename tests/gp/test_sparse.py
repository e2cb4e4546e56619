"""SparseGP: the ◆ API's behaviour, input errors, state snapshots and settings."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.errors import InputError
from gp_ctc.gp import FitOptions, OnlineOptions, SparseGP, SparseGPState

__all__: list[str] = []


@pytest.fixture(scope="module")
def fitted():
    X, y = smooth_data(300, 3, 0)
    return SparseGP(n_active=20, fitting=FitOptions(maxiter=30)).fit(X, y), X, y


def test_design_constructor_keywords_and_fitted_attributes(fitted):
    """The DESIGN keywords work positionally and by name; fitted attributes have their shapes."""
    gp, X, y = fitted
    same = SparseGP(20, "max_error", "vfe", True, None, 0, fitting=FitOptions(maxiter=30))
    same.fit(X, y)
    np.testing.assert_array_equal(same.active_, gp.active_)
    assert gp.active_.shape == (20,) and gp.active_X_.shape == (20, 3) and gp.d_ == 3
    assert set(gp.params_) == {"lengthscales", "signal_var", "noise_var"}
    assert gp.n_updates_ == 0 and gp.posterior_.Xa.shape == (20, 3)


def test_state_round_trip_is_bit_identical_and_independent(fitted):
    """from_state(state()) predicts exactly as the model, online continuation included; the
    snapshot does not follow later updates of either model."""
    gp, X, y = fitted
    gp = SparseGP.from_state(gp.state())  # a copy: the module fixture stays untouched
    gp.update(X[0] + 0.1, 2.0)
    snap = gp.state()
    assert isinstance(snap, SparseGPState) and snap.n_updates == 1
    copy = SparseGP.from_state(snap)
    Xs = smooth_data(20, 3, 1)[0]
    for model in (gp, copy):
        model.update(X[1] + 0.2, -1.0)
    np.testing.assert_array_equal(copy.predict(Xs, return_std=True)[1],
                                  gp.predict(Xs, return_std=True)[1])
    assert copy.predict_one(Xs[0]) == gp.predict_one(Xs[0])
    assert snap.online.count == gp.state().online.count - 1  # the snapshot did not move
    assert SparseGP.from_state(snap).n_updates_ == 1


def test_load_state_takes_a_snapshot_in_place_and_refuses_another_model(fitted):
    """load_state: an unfitted model with the same settings predicts as the snapshot's model;
    a snapshot of a model with another n_active is refused, naming the setting."""
    gp, X, y = fitted
    twin = SparseGP(**gp.settings)
    twin.load_state(gp.state())
    np.testing.assert_array_equal(twin.predict(X[:5], return_std=True)[1],
                                  gp.predict(X[:5], return_std=True)[1])
    other = SparseGP(**{**gp.settings, "n_active": gp.n_active + 1})
    with pytest.raises(ValueError, match="n_active"):
        other.load_state(gp.state())


def test_settings_make_an_unfitted_copy(fitted):
    """SparseGP(**gp.settings) has the same settings and refits to the same model."""
    gp, X, y = fitted
    twin = SparseGP(**gp.settings)
    assert twin.settings == gp.settings and twin.n_updates_ == 0
    with pytest.raises(RuntimeError, match="not fitted"):
        twin.predict(X)
    np.testing.assert_array_equal(twin.fit(X, y).predict(X[:5]), gp.predict(X[:5]))


def test_window_follows_the_data(fitted):
    """window_: after a fit its last window of points; after updates the window, oldest first."""
    gp, X, y = fitted
    gp = SparseGP.from_state(gp.state())
    assert len(gp.window_[1]) == 300
    small = SparseGP(n_active=5, online=OnlineOptions(window=4), optimize=False)
    for i in range(6):
        small.update(X[i], y[i])
    np.testing.assert_array_equal(small.window_[1], y[2:6])
    with pytest.raises(RuntimeError, match="no data"):
        _ = SparseGP().window_


@pytest.mark.parametrize(
    ("X", "y", "match"),
    [
        (np.zeros(5), np.zeros(5), r"X must be 2-D .* got shape \(5,\)"),
        (np.zeros((5, 2)), np.zeros(4), r"y has shape \(4,\), expected \(5,\)"),
        (np.zeros((0, 2)), np.zeros(0), "X is empty"),
        (np.array([[0.0, np.nan]] * 3), np.zeros(3), "X contains NaN"),
        (np.zeros((3, 2)), np.array([0.0, np.inf, 1.0]), "y contains NaN or inf"),
    ],
)
def test_bad_training_data_raise_clear_errors(X, y, match):
    """Wrong shapes, empty data and non-finite values raise InputError naming the argument."""
    with pytest.raises(InputError, match=match):
        SparseGP(n_active=2).fit(X, y)


def test_other_misuse_raises_clear_errors(fitted):
    """n_active > n, predict before fit, wrong predict shapes and bad options are reported."""
    gp, X, y = fitted
    with pytest.raises(InputError, match=r"n_active=500 exceeds .* n=300.*n_active=None"):
        SparseGP(n_active=500).fit(X, y)
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().predict(X)
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().predict_one(X[0])
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().log_marginal_likelihood()
    with pytest.raises(InputError, match=r"Xs has shape \(4, 2\), expected \(n, 3\)"):
        gp.predict(np.zeros((4, 2)))
    with pytest.raises(InputError, match=r"x has shape \(2,\), expected \(3,\)"):
        gp.predict_one(np.zeros(2))
    with pytest.raises(InputError, match="selection"):
        SparseGP(selection="best")
    with pytest.raises(InputError, match="objective"):
        SparseGP(objective="elbo")
    with pytest.raises(InputError, match="n_active"):
        SparseGP(n_active=0)
    with pytest.raises(InputError, match="lengthscales"):
        SparseGP(params={"lengthscales": [1.0, 2.0], "signal_var": 1.0,
                         "noise_var": 0.1}).fit(X, y)
    with pytest.raises(InputError, match="active indices"):
        SparseGP().fit(X, y, active=[0, 400])
    with pytest.raises(InputError, match="y contains NaN"):
        gp.update(X[0], np.nan)


def test_bad_bounds_are_input_errors():
    """Inverted bounds and missing keys raise InputError."""
    X, y = smooth_data(50, 2, 5)
    with pytest.raises(InputError, match="0 < lo <= hi"):
        SparseGP(n_active=5, param_bounds={"lengthscales": (2.0, 1.0), "signal_var": (1, 2),
                                           "noise_var": (0.1, 0.2)}).fit(X, y)
    with pytest.raises(InputError, match=r"missing \['noise_var'\]"):
        SparseGP(n_active=5, param_bounds={"lengthscales": (1, 2), "signal_var": (1, 2)}).fit(X, y)


def test_param_bounds_hold_during_fit():
    """Optimised hyperparameters stay inside user bounds."""
    X, y = smooth_data(400, 2, 3)
    bounds = {"lengthscales": (2.0, 5.0), "signal_var": (0.5, 2.0), "noise_var": (0.05, 0.1)}
    p = SparseGP(n_active=15, param_bounds=bounds).fit(X, y).params_
    assert np.all((p["lengthscales"] >= 2.0 - 1e-9) & (p["lengthscales"] <= 5.0 + 1e-9))
    assert 0.5 - 1e-9 <= p["signal_var"] <= 2.0 + 1e-9
    assert 0.05 - 1e-9 <= p["noise_var"] <= 0.1 + 1e-9
