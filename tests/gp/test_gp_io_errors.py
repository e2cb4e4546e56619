"""Save/load round trips (bit-identical), file format checks and input validation errors."""

from __future__ import annotations

import os

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.gp import MultiOutputSparseGP, SparseGP


@pytest.fixture(scope="module")
def fitted():
    X, y = smooth_data(300, 3, 0)
    return SparseGP(n_active=20, maxiter=30).fit(X, y), X, y


def test_save_load_round_trip_is_bit_identical(fitted, tmp_path):
    """A loaded model predicts exactly what the saved one did (fitted and after updates)."""
    gp, X, y = fitted
    Xs = smooth_data(50, 3, 1)[0]
    path = tmp_path / "model.npz"
    gp.save(path)
    back = SparseGP.load(path)
    for a, b in zip(gp.predict(Xs, return_std=True), back.predict(Xs, return_std=True),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    assert back.log_marginal_likelihood() == gp.log_marginal_likelihood()
    np.testing.assert_array_equal(back.active_, gp.active_)
    for model in (gp, back):  # identical online continuation too
        model.update(X[0] + 0.1, 2.0)
    np.testing.assert_array_equal(gp.predict(Xs), back.predict(Xs))
    assert gp.predict_one(Xs[0]) == back.predict_one(Xs[0])
    gp.save(path)
    np.testing.assert_array_equal(SparseGP.load(path).predict(Xs), gp.predict(Xs))
    assert [p.name for p in tmp_path.iterdir()] == ["model.npz"]  # no temp files left


def test_multi_output_round_trip_and_shapes(tmp_path):
    """Multi-output predict gives (n, p) arrays and survives save/load bit for bit."""
    X, y = smooth_data(200, 2, 2)
    Y = np.column_stack([y, -2 * y, y**2])
    mo = MultiOutputSparseGP(n_active=10, maxiter=20).fit(X, Y)
    mean, std = mo.predict(X[:7], return_std=True)
    assert mean.shape == (7, 3) and std.shape == (7, 3)
    m1, s1 = mo.predict_one(X[0])
    assert m1.shape == (3,) and s1.shape == (3,)
    assert mo.update(X[1] + 0.3, np.array([1.0, 2.0, 3.0])).shape == (3,)
    mo.save(tmp_path / "multi.npz")
    back = MultiOutputSparseGP.load(tmp_path / "multi.npz")
    np.testing.assert_array_equal(back.predict(X[:7]), mo.predict(X[:7]))
    with pytest.raises(ValueError, match="MultiOutputSparseGP"):
        SparseGP.load(tmp_path / "multi.npz")


def test_unknown_version_and_foreign_files_raise(fitted, tmp_path):
    """Wrong format_version or a non-model file gives a ValueError naming the file."""
    gp, _, _ = fitted
    gp.save(tmp_path / "m.npz")
    arrs = dict(np.load(tmp_path / "m.npz"))
    arrs["format_version"] = np.asarray(99)
    np.savez(tmp_path / "v99.npz", **arrs)
    with pytest.raises(ValueError, match=r"v99\.npz.*format_version 99"):
        SparseGP.load(tmp_path / "v99.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="other.npz"):
        SparseGP.load(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        SparseGP.load(tmp_path / "junk.npz")


def test_failed_save_leaves_existing_file_untouched(fitted, tmp_path, monkeypatch):
    """A write that fails midway keeps the previous file intact and leaves no temp file."""
    gp, _, _ = fitted
    path = tmp_path / "keep.npz"
    gp.save(path)
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        gp.save(path)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["keep.npz"]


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
    """Wrong shapes, empty data and non-finite values raise ValueError naming the argument."""
    with pytest.raises(ValueError, match=match):
        SparseGP(n_active=2).fit(X, y)


def test_other_misuse_raises_clear_errors(fitted):
    """n_active > n, predict before fit, wrong predict shapes and bad options are reported."""
    gp, X, y = fitted
    with pytest.raises(ValueError, match=r"n_active=500 exceeds .* n=300.*n_active=None"):
        SparseGP(n_active=500).fit(X, y)
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().predict(X)
    with pytest.raises(RuntimeError, match="not fitted"):
        SparseGP().log_marginal_likelihood()
    with pytest.raises(ValueError, match=r"Xs has shape \(4, 2\), expected \(n, 3\)"):
        gp.predict(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"x has shape \(2,\), expected \(3,\)"):
        gp.predict_one(np.zeros(2))
    with pytest.raises(ValueError, match="selection"):
        SparseGP(selection="best")
    with pytest.raises(ValueError, match="objective"):
        SparseGP(objective="elbo")
    with pytest.raises(ValueError, match="lengthscales"):
        SparseGP(params={"lengthscales": [1.0, 2.0], "signal_var": 1.0,
                         "noise_var": 0.1}).fit(X, y)
    with pytest.raises(ValueError, match="active indices"):
        SparseGP().fit(X, y, active=[0, 400])
    with pytest.raises(ValueError, match="y contains NaN"):
        gp.update(X[0], np.nan)


def test_multi_output_keeps_its_hyperparameter_bounds(tmp_path):
    """Bounds given to a multi-output model survive save/load, so a refit stays bounded."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (60, 2))
    Y = np.stack([np.sin(X[:, 0]), np.cos(X[:, 1])], axis=1)
    bounds = {"lengthscales": (0.5, 2.0), "signal_var": (0.1, 1.0), "noise_var": (1e-4, 1e-2)}
    MultiOutputSparseGP(n_active=8, maxiter=5, param_bounds=bounds).fit(X, Y).save(tmp_path / "m.npz")
    back = MultiOutputSparseGP.load(tmp_path / "m.npz").fit(X, Y)
    for key, (lo, hi) in bounds.items():
        np.testing.assert_allclose(back.kwargs["param_bounds"][key], (lo, hi))
        for gp in back.models_:
            assert np.all(lo - 1e-12 <= gp.params_[key]) and np.all(gp.params_[key] <= hi + 1e-12)


def test_settings_missing_from_a_file_get_none_or_their_default(tmp_path):
    """None-valued settings are not stored and come back as None; a setting newer than the
    file (here em_starts, dropped from it) gets its default instead of None."""
    X, y = smooth_data(200, 3, 0)
    gp = SparseGP(n_active=15, seed=None, max_opt_points=None, em_starts=2, maxiter=20).fit(X, y)
    path = tmp_path / "model.npz"
    gp.save(path)
    back = SparseGP.load(path)
    assert (back.seed, back.max_opt_points, back.em_starts) == (None, None, 2)
    arrays = dict(np.load(path))
    del arrays["cfg/em_starts"]
    np.savez(tmp_path / "older.npz", **arrays)
    older = SparseGP.load(tmp_path / "older.npz")
    assert older.em_starts == 1 and older.seed is None
    np.testing.assert_array_equal(older.predict(X[:5]), gp.predict(X[:5]))
