"""MultiOutputSparseGP: shared or per-output models, shapes, the stacked one-point path."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.errors import InputError
from gp_ctc.gp import FitOptions, MultiOutputSparseGP, SparseGP

__all__: list[str] = []

FAST = FitOptions(maxiter=20)


def test_shared_settings_fit_one_model_per_column():
    """Each column gets the model a SparseGP with the same settings fits; shapes are (n, p)."""
    X, y = smooth_data(200, 2, 2)
    Y = np.column_stack([y, -2 * y, y**2])
    mo = MultiOutputSparseGP(n_active=10, fitting=FAST).fit(X, Y)
    assert mo.n_outputs_ == 3 and len(mo.params_) == len(mo.active_) == 3
    mean, std = mo.predict(X[:7], return_std=True)
    assert mean.shape == (7, 3) and std.shape == (7, 3)
    alone = SparseGP(n_active=10, fitting=FAST).fit(X, Y[:, 1])
    np.testing.assert_array_equal(mean[:, 1], alone.predict(X[:7]))
    assert mo.log_marginal_likelihood() == pytest.approx(
        sum(g.log_marginal_likelihood() for g in mo.models_), rel=1e-15)


def test_predict_one_equals_each_outputs_own_after_fit_and_updates():
    """The stacked one-point path equals every output's predict_one, fitted and online."""
    X, y = smooth_data(200, 2, 3)
    mo = MultiOutputSparseGP(n_active=8, fitting=FAST).fit(X, np.column_stack([y, np.cos(y)]))
    for step in range(3):
        if step:
            assert mo.update(X[step] + 0.3, np.array([1.0, -1.0])).shape == (2,)
        for x in smooth_data(8, 2, 4 + step)[0]:
            mean, std = mo.predict_one(x)
            for j, g in enumerate(mo.models_):
                assert (mean[j], std[j]) == pytest.approx(g.predict_one(x), rel=1e-9, abs=1e-12)
    assert mo.point_predictor() is mo.point_predictor()  # cached until the next update


def test_given_models_keep_their_own_settings():
    """Per-output models (own seeds and hyperparameters) are fitted in place, p fixed."""
    X, y = smooth_data(150, 2, 5)
    p = {"lengthscales": np.ones(2), "signal_var": 1.0, "noise_var": 0.01}
    models = [SparseGP(n_active=6, selection="random", seed=s, optimize=False, params=p)
              for s in (1, 2)]
    mo = MultiOutputSparseGP(models=models).fit(X, np.column_stack([y, y]))
    assert mo.models_ is not models and mo.models_[0] is models[0]
    assert not np.array_equal(mo.active_[0], mo.active_[1])  # the seeds differ
    with pytest.raises(InputError, match="y has 3 outputs, the model 2"):
        mo.fit(X, np.column_stack([y, y, y]))


def test_online_from_nothing_fixes_the_number_of_outputs():
    """The first update of a never-fitted model fixes p; later ones must match it."""
    mo = MultiOutputSparseGP(params={"lengthscales": np.ones(2), "signal_var": 1.0,
                                     "noise_var": 0.01})
    with pytest.raises(RuntimeError, match="not fitted"):
        mo.predict_one(np.zeros(2))
    assert mo.update(np.zeros(2), [0.5, 1.0, 2.0]).tolist() == [True, True, True]
    with pytest.raises(InputError, match=r"expected \(3,\)"):
        mo.update(np.zeros(2), [1.0, 2.0])


def test_fits_side_by_side_equal_the_fits_one_by_one():
    """Threads and forked processes (workers=2, 3) give every output the model it gets alone, to
    the last bit (each model has its own seed; BLAS runs one thread either way); a model allowed
    several BLAS threads is fitted alone; a bad worker count is an input error."""
    X, y = smooth_data(300, 2, 8)
    Y = np.column_stack([y, np.sin(3 * y), y**2, -y])
    one = MultiOutputSparseGP(n_active=12, fitting=FAST, seed=3).fit(X, Y, workers=1)
    for workers, how in [(2, None), (3, "threads"), (2, "processes"), (3, "processes")]:
        side = MultiOutputSparseGP(n_active=12, fitting=FAST, seed=3).fit(X, Y, workers=workers,
                                                                          how=how)
        np.testing.assert_array_equal(side.predict(X[:9]), one.predict(X[:9]))
        assert [g.active_.tolist() for g in side.models_] == [g.active_.tolist() for g in one.models_]
        assert side.log_marginal_likelihood() == one.log_marginal_likelihood()
    from gp_ctc.gp.multi import _fit_workers
    assert _fit_workers(None, [SparseGP(blas_threads=None), SparseGP()]) == 1
    assert _fit_workers(8, [SparseGP(), SparseGP()]) == 2
    with pytest.raises(InputError, match="workers"):
        MultiOutputSparseGP(n_active=3).fit(X, Y, workers=0)


@pytest.mark.parametrize("how", ["processes", "threads"])
def test_fits_side_by_side_raise_their_warnings_and_errors_here(how):
    """A fit's warning reaches the caller once per output, from a child process as from a
    thread; a fit's error is raised here, naming its cause."""
    X = np.repeat(smooth_data(4, 2, 9)[0], 5, axis=0)  # 4 distinct inputs, 20 rows
    Y = np.column_stack([X[:, 0], X[:, 1]])
    with pytest.warns(RuntimeWarning, match="only 4 of the requested 6") as caught:
        MultiOutputSparseGP(n_active=6, fitting=FAST).fit(X, Y, workers=2, how=how)
    assert sum("only 4 of the requested 6" in str(w.message) for w in caught) == 2
    with pytest.raises(InputError, match="n_active=30 exceeds"):
        MultiOutputSparseGP(models=[SparseGP(n_active=3), SparseGP(n_active=30)]).fit(
            X, Y, workers=2, how=how)
    with pytest.raises(InputError, match="how must be one of"):
        MultiOutputSparseGP(n_active=3).fit(X, Y, how="fork")


def test_fit_threads_sets_the_default_share_of_cores(monkeypatch):
    """workers=None: one thread per core, or what the innermost fit_threads block allows (a
    sweep's cell has one core); an explicit count is kept."""
    from gp_ctc.gp import fit_threads
    from gp_ctc.gp.multi import _fit_workers

    monkeypatch.setattr("os.cpu_count", lambda: 4)
    models = [SparseGP() for _ in range(6)]
    assert _fit_workers(None, models) == 4
    with fit_threads(1):
        assert _fit_workers(None, models) == 1 and _fit_workers(3, models) == 3
        with fit_threads(2):
            assert _fit_workers(None, models) == 2
        assert _fit_workers(None, models) == 1
    assert _fit_workers(None, models) == 4
    with pytest.raises(ValueError, match="threads"):
        with fit_threads(0):
            pass


def test_bad_arguments_are_input_errors():
    """Models and keywords together, no models, wrong target shapes."""
    with pytest.raises(InputError, match="either"):
        MultiOutputSparseGP(models=[SparseGP()], n_active=3)
    with pytest.raises(InputError, match="either"):
        MultiOutputSparseGP(models=[])
    with pytest.raises(InputError, match="selection"):
        MultiOutputSparseGP(selection="best")
    X, _ = smooth_data(20, 2, 6)
    with pytest.raises(InputError, match=r"y has shape \(19, 2\), expected \(20, p\)"):
        MultiOutputSparseGP(n_active=3).fit(X, np.zeros((19, 2)))


def test_forked_processes_only_where_forking_is_silent(monkeypatch):
    """The default is processes on Linux up to Python 3.11 outside daemonic processes."""
    import multiprocessing
    import sys

    from gp_ctc.gp.side_by_side import forked_processes_available

    expected = sys.platform.startswith("linux") and sys.version_info < (3, 12)
    assert forked_processes_available() is expected
    monkeypatch.setattr(multiprocessing.current_process(), "daemon", True, raising=False)
    assert forked_processes_available() is False
