"""StackedPredictor: several GPs at one input equal their own one-point predictions."""

from __future__ import annotations

import pytest
from gp_reference import smooth_data

from gp_ctc.gp import SparseGP, StackedPredictor


def test_stacked_equals_each_gps_predict_one():
    """Means and stds of the stacked evaluation equal predict_one of every GP."""
    X, y = smooth_data(300, 3, 7)
    gps = [SparseGP(n_active=20, seed=s).fit(X, y * (s + 1) + s) for s in range(3)]
    stacked = StackedPredictor(gps)
    for x in smooth_data(10, 3, 8)[0]:
        mean, std = stacked.predict_one(x)
        for j, gp in enumerate(gps):
            m, s = gp.predict_one(x)
            assert mean[j] == pytest.approx(m, rel=1e-10, abs=1e-10)  # targets are O(1-10)
            assert std[j] == pytest.approx(s, rel=1e-8, abs=1e-10)


def test_stacked_pads_unequal_active_sets():
    """GPs with different active-set sizes stack (padded) and still match predict_one."""
    X, y = smooth_data(200, 2, 9)
    gps = [SparseGP(n_active=5).fit(X, y), SparseGP(n_active=12).fit(X, 2 * y)]
    stacked = StackedPredictor(gps)
    for x in smooth_data(5, 2, 10)[0]:
        mean, std = stacked.predict_one(x)
        for j, gp in enumerate(gps):
            assert (mean[j], std[j]) == pytest.approx(gp.predict_one(x), rel=1e-8, abs=1e-10)


def test_stacked_rejects_mixed_input_sizes():
    """GPs of different input sizes cannot share one input."""
    X, y = smooth_data(50, 2, 11)
    X3, y3 = smooth_data(50, 3, 12)
    with pytest.raises(ValueError, match="one input size"):
        StackedPredictor([SparseGP(n_active=5).fit(X, y), SparseGP(n_active=5).fit(X3, y3)])
