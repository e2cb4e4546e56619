"""Online options beyond the report: novelty insertion and user bounds on hyperparameters."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.gp import SparseGP

P2 = {"lengthscales": np.array([0.5, 0.5]), "signal_var": 1.0, "noise_var": 0.01}


def test_novelty_inserts_a_well_predicted_point_far_from_the_active_set():
    """A point the mean already fits is inserted only when novelty is on and it is far away."""
    plain = SparseGP(n_active=10, params=P2, insert_threshold=1e9)
    novel = SparseGP(n_active=10, params=P2, insert_threshold=1e9, novelty_threshold=0.5)
    for gp in (plain, novel):
        gp.update(np.zeros(2), 0.0)  # first point always inserted
    far = np.array([3.0, 3.0])  # prior mean 0 there equals the target: zero error
    assert not plain.update(far, 0.0)
    assert novel.update(far, 0.0)
    assert not novel.update(far + 1e-3, 0.0)  # close to an active point: not novel


def test_param_bounds_hold_during_fit_and_online_reoptimisation():
    """Optimised hyperparameters stay inside user bounds, which survive save/load."""
    X, y = smooth_data(400, 2, 3)
    bounds = {"lengthscales": (2.0, 5.0), "signal_var": (0.5, 2.0), "noise_var": (0.05, 0.1)}
    gp = SparseGP(n_active=15, param_bounds=bounds, reoptimize_every=50, window=200).fit(X, y)
    for i in range(120):
        gp.update(X[i], y[i])
    p = gp.params_
    assert np.all((p["lengthscales"] >= 2.0 - 1e-9) & (p["lengthscales"] <= 5.0 + 1e-9))
    assert 0.5 - 1e-9 <= p["signal_var"] <= 2.0 + 1e-9
    assert 0.05 - 1e-9 <= p["noise_var"] <= 0.1 + 1e-9


def test_param_bounds_round_trip(tmp_path):
    """Bounds are saved and restored with the model."""
    X, y = smooth_data(100, 2, 4)
    bounds = {"lengthscales": (np.array([0.1, 0.2]), np.array([3.0, 4.0])),
              "signal_var": (0.1, 10.0), "noise_var": (1e-4, 1.0)}
    gp = SparseGP(n_active=10, param_bounds=bounds).fit(X, y)
    gp.save(tmp_path / "g.npz")
    back = SparseGP.load(tmp_path / "g.npz")
    assert np.array_equal(back.param_bounds["lengthscales"][1], [3.0, 4.0])
    assert np.array_equal(back.predict(X), gp.predict(X))


def test_bad_bounds_and_novelty_are_rejected():
    """Inverted bounds, missing keys and a novelty outside [0, 1] raise ValueError."""
    X, y = smooth_data(50, 2, 5)
    with pytest.raises(ValueError, match="0 < lo <= hi"):
        SparseGP(n_active=5, param_bounds={"lengthscales": (2.0, 1.0), "signal_var": (1, 2),
                                           "noise_var": (0.1, 0.2)}).fit(X, y)
    with pytest.raises(ValueError, match=r"missing \['noise_var'\]"):
        SparseGP(n_active=5, param_bounds={"lengthscales": (1, 2), "signal_var": (1, 2)}).fit(X, y)
    with pytest.raises(ValueError, match="novelty_threshold must be in"):
        SparseGP(novelty_threshold=2.0)
