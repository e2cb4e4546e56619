"""Save/load: bit-identical round trips, the format-1 layout, and file errors naming the file."""

from __future__ import annotations

import os

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.errors import InputError
from gp_ctc.gp import FitOptions, MultiOutputSparseGP, OnlineOptions, SparseGP, load_model

__all__: list[str] = []

# The format-1 layout of a fitted-then-updated SparseGP (an old reader reads what we write:
# settings added later, such as the re-optimisation mode, are extra cfg/ keys it ignores, and a
# file without them loads with their defaults).
FORMAT_2_KEYS = {
    "format_version", "kind",
    *(f"cfg/{k}" for k in ("n_active", "selection", "objective", "optimize", "seed", "window",
                           "reoptimize_every", "insert_threshold", "novelty_threshold",
                           "multi_start", "em_starts", "max_em_rounds", "em_tol", "em_screen", "maxiter",
                           "max_opt_points", "refine_iters", "min_auto_points", "refactor_every",
                           "min_cond_var", "blas_threads", "reoptimize", "reoptimize_delay",
                           "schedule_offset")),
    *(f"params/{k}" for k in ("lengthscales", "signal_var", "noise_var")),
    *(f"state/{k}" for k in ("n_seen", "n_updates", "auto_params", "d", "_active", "_active_y",
                             "_lml", "tail_X", "tail_y")),
    *(f"post/{k}" for k in ("Xa", "lengthscales", "signal_var", "noise_var", "L", "LA", "alpha",
                            "jitter")),
    *(f"online/{k}" for k in ("lengthscales", "signal_var", "noise_var", "jitter", "Xa", "ya",
                              "ids", "L", "LM", "b", "alpha", "Kbuf", "Xw", "yw", "valid", "head",
                              "count")),
}


@pytest.fixture(scope="module")
def fitted():
    X, y = smooth_data(300, 3, 0)
    return SparseGP(n_active=20, fitting=FitOptions(maxiter=30)).fit(X, y), X, y


def test_save_load_round_trip_is_bit_identical(fitted, tmp_path):
    """A loaded model predicts exactly what the saved one did (fitted and after updates)."""
    gp, X, y = fitted
    gp = SparseGP.from_state(gp.state())  # keep the fixture unchanged
    Xs = smooth_data(50, 3, 1)[0]
    path = tmp_path / "model.npz"
    gp.save(path)
    back = SparseGP.load(path)
    for a, b in zip(gp.predict(Xs, return_std=True), back.predict(Xs, return_std=True),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    assert back.log_marginal_likelihood() == gp.log_marginal_likelihood()
    np.testing.assert_array_equal(back.active_, gp.active_)
    assert back.settings.keys() == gp.settings.keys() and back.fitting == gp.fitting
    for model in (gp, back):  # identical online continuation too
        model.update(X[0] + 0.1, 2.0)
    np.testing.assert_array_equal(gp.predict(Xs), back.predict(Xs))
    assert gp.predict_one(Xs[0]) == back.predict_one(Xs[0])
    gp.save(path)
    assert set(np.load(path).files) == FORMAT_2_KEYS
    again = SparseGP.load(path)
    np.testing.assert_array_equal(again.predict(Xs), gp.predict(Xs))
    assert again.n_updates_ == 1
    assert [p.name for p in tmp_path.iterdir()] == ["model.npz"]  # no temp files left


def test_format_1_online_state_still_loads(fitted, tmp_path):
    """A version-1 file stores an online state's L_A = L L_M instead of L_M: it loads, predicts
    what the model did and continues online the same, to rounding."""
    gp, X, y = fitted
    gp = SparseGP.from_state(gp.state())
    gp.update(X[0] + 0.1, 2.0)
    arrs = dict(np.load(_saved(gp, tmp_path / "v2.npz")))
    arrs["format_version"] = np.asarray(1)
    arrs["online/LA"] = arrs.pop("online/L") @ arrs.pop("online/LM")
    arrs["online/L"] = np.load(tmp_path / "v2.npz")["online/L"]
    np.savez(tmp_path / "v1.npz", **arrs)
    old = SparseGP.load(tmp_path / "v1.npz")
    Xs = smooth_data(50, 3, 1)[0]
    for a, b in zip(gp.predict(Xs, return_std=True), old.predict(Xs, return_std=True), strict=True):
        np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12)
    for model in (gp, old):
        model.update(X[1] + 0.1, -1.0)
    np.testing.assert_allclose(old.predict(Xs), gp.predict(Xs), rtol=1e-8, atol=1e-10)


def _saved(gp: SparseGP, path):
    gp.save(path)
    return path


def test_multi_output_round_trip(tmp_path):
    """Multi-output models (shared settings or given models) survive save/load bit for bit."""
    X, y = smooth_data(200, 2, 2)
    Y = np.column_stack([y, -2 * y, y**2])
    shared = MultiOutputSparseGP(n_active=10, fitting=FitOptions(maxiter=20)).fit(X, Y)
    shared.update(X[1] + 0.3, np.array([1.0, 2.0, 3.0]))
    given = MultiOutputSparseGP(models=[SparseGP(n_active=5, seed=s) for s in (4, 5)])
    given.fit(X, Y[:, :2])
    for mo in (shared, given):
        mo.save(tmp_path / "multi.npz")
        back = MultiOutputSparseGP.load(tmp_path / "multi.npz")
        np.testing.assert_array_equal(back.predict(X[:7]), mo.predict(X[:7]))
        np.testing.assert_array_equal(back.predict_one(X[0])[1], mo.predict_one(X[0])[1])
        assert (back.settings is None) == (mo.settings is None)
    with pytest.raises(InputError, match="MultiOutputSparseGP"):
        SparseGP.load(tmp_path / "multi.npz")


def test_multi_output_keeps_its_hyperparameter_bounds(tmp_path):
    """Bounds given to a multi-output model survive save/load, so a refit stays bounded."""
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (60, 2))
    Y = np.stack([np.sin(X[:, 0]), np.cos(X[:, 1])], axis=1)
    bounds = {"lengthscales": (0.5, 2.0), "signal_var": (0.1, 1.0), "noise_var": (1e-4, 1e-2)}
    MultiOutputSparseGP(n_active=8, fitting=FitOptions(maxiter=5),
                        param_bounds=bounds).fit(X, Y).save(tmp_path / "m.npz")
    back = MultiOutputSparseGP.load(tmp_path / "m.npz").fit(X, Y)
    for key, (lo, hi) in bounds.items():
        np.testing.assert_allclose(back.settings["param_bounds"][key], (lo, hi))
        for gp in back.models_:
            assert np.all(lo - 1e-12 <= gp.params_[key]) and np.all(gp.params_[key] <= hi + 1e-12)


def test_param_bounds_round_trip(tmp_path):
    """Per-dimension bounds are saved and restored with the model."""
    X, y = smooth_data(100, 2, 4)
    bounds = {"lengthscales": (np.array([0.1, 0.2]), np.array([3.0, 4.0])),
              "signal_var": (0.1, 10.0), "noise_var": (1e-4, 1.0)}
    gp = SparseGP(n_active=10, param_bounds=bounds).fit(X, y)
    gp.save(tmp_path / "g.npz")
    back = SparseGP.load(tmp_path / "g.npz")
    assert np.array_equal(back.param_bounds["lengthscales"][1], [3.0, 4.0])
    assert np.array_equal(back.predict(X), gp.predict(X))


def test_settings_missing_from_a_file_get_none_or_their_default(tmp_path):
    """None-valued settings are not stored and come back as None; a setting newer than the
    file (here em_starts, dropped from it) gets its default instead of None."""
    X, y = smooth_data(200, 3, 0)
    gp = SparseGP(n_active=15, seed=None, fitting=FitOptions(max_opt_points=None, em_starts=2,
                                                             maxiter=20),
                  online=OnlineOptions(window=77)).fit(X, y)
    path = tmp_path / "model.npz"
    gp.save(path)
    back = SparseGP.load(path)
    assert (back.seed, back.fitting.max_opt_points, back.fitting.em_starts) == (None, None, 2)
    assert back.online.window == 77
    arrays = dict(np.load(path))
    del arrays["cfg/em_starts"]
    np.savez(tmp_path / "older.npz", **arrays)
    older = SparseGP.load(tmp_path / "older.npz")
    assert older.fitting.em_starts == 1 and older.seed is None
    np.testing.assert_array_equal(older.predict(X[:5]), gp.predict(X[:5]))


def test_unreadable_and_foreign_files_are_input_errors_naming_the_file(fitted, tmp_path):
    """Wrong format_version, a non-model file, junk, a missing file or a model file with a
    field missing raise InputError (a ValueError) naming the file."""
    gp, _, _ = fitted
    gp.save(tmp_path / "m.npz")
    arrs = dict(np.load(tmp_path / "m.npz"))
    np.savez(tmp_path / "v99.npz", **{**arrs, "format_version": np.asarray(99)})
    with pytest.raises(InputError, match=r"v99\.npz.*format_version 99"):
        SparseGP.load(tmp_path / "v99.npz")
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    with pytest.raises(InputError, match="other.npz"):
        SparseGP.load(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="junk.npz"):
        SparseGP.load(tmp_path / "junk.npz")
    (tmp_path / "cut.npz").write_bytes((tmp_path / "m.npz").read_bytes()[:300])
    with pytest.raises(InputError, match="cut.npz"):
        SparseGP.load(tmp_path / "cut.npz")
    with pytest.raises(InputError, match="absent.npz"):
        load_model(tmp_path / "absent.npz")
    del arrs["state/n_seen"]
    np.savez(tmp_path / "partial.npz", **arrs)
    with pytest.raises(InputError, match=r"partial\.npz: incomplete or invalid SparseGP.*n_seen"):
        SparseGP.load(tmp_path / "partial.npz")
    np.savez(tmp_path / "alien.npz", format_version=np.asarray(1), kind=np.asarray("Forest"))
    with pytest.raises(InputError, match="unknown model kind 'Forest'"):
        load_model(tmp_path / "alien.npz")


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
