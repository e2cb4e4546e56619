"""Multi-start hyperparameter initialisation: noisy data must not collapse to all-noise fits."""

from __future__ import annotations

import numpy as np
import pytest

from gp_ctc.gp import SparseGP, hyper


def _noisy_problem(seed: int, n: int = 3000, d: int = 6):
    """A smooth 6-D function observed with noise as large as the function (SNR 1)."""
    rng = np.random.default_rng(seed)

    def f(X):
        return np.sin(2 * X[:, 0]) * X[:, 3] + 0.5 * X[:, 1] * X[:, 2]

    X, Xt = rng.uniform(-1, 1, (n, d)), rng.uniform(-1, 1, (2000, d))
    y = f(X) + f(X).std() * rng.standard_normal(n)
    return X, y, Xt, f(Xt)


def test_init_candidates_span_lengthscales_and_noise_levels():
    """Nine starts: lengthscales 0.5, 1, 2 times the default; noise 1, 10, 50 % of var(y)."""
    X, y, _, _ = _noisy_problem(0, n=200)
    base, vy = hyper.init_params(X, y), np.var(y)
    starts = hyper.init_candidates(X, y)
    assert len(starts) == 9
    ratios = sorted({round(float(s["lengthscales"][0] / base["lengthscales"][0]), 6) for s in starts})
    assert ratios == [0.5, 1.0, 2.0]
    assert sorted({round(s["noise_var"] / vy, 6) for s in starts}) == [0.01, 0.1, 0.5]
    assert all(np.isclose(s["signal_var"] + s["noise_var"], vy) for s in starts)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_multi_start_learns_the_signal_under_heavy_noise(seed):
    """At SNR 1 the multi-start fit finds the function (nMSE < 0.05) and its objective is no
    worse (within 0.5 %: both are local optima) than that of the single default start, which
    slides into the all-noise optimum on some of these seeds."""
    X, y, Xt, ft = _noisy_problem(seed)
    multi = SparseGP(30, objective="dtc", seed=0).fit(X, y)
    single = SparseGP(30, objective="dtc", multi_start=False, seed=0).fit(X, y)
    nmse = np.mean((multi.predict(Xt) - ft) ** 2) / np.var(ft)
    assert nmse < 0.05
    lml_single = single.log_marginal_likelihood()
    assert multi.log_marginal_likelihood() >= lml_single - 0.005 * abs(lml_single)


def test_given_params_skip_the_multi_start():
    """User hyperparameters are the start: fitting with optimize=False keeps them exactly."""
    X, y, _, _ = _noisy_problem(0, n=300)
    p = {"lengthscales": np.full(6, 0.7), "signal_var": 0.3, "noise_var": 0.05}
    gp = SparseGP(20, params=p, optimize=False).fit(X, y)
    assert gp.params_["signal_var"] == 0.3 and gp.params_["noise_var"] == 0.05
    np.testing.assert_array_equal(gp.params_["lengthscales"], p["lengthscales"])


def test_more_em_starts_keep_the_best_final_objective():
    """em_starts = k runs the full EM fit from the k best pilot starts and keeps the highest
    final objective: the first of them is the em_starts = 1 fit, so the objective can only
    rise, and the kept model is the one that objective belongs to."""
    X, y, _, _ = _noisy_problem(5, n=1500)
    one = SparseGP(n_active=20, objective="dtc", seed=3).fit(X, y)
    three = SparseGP(n_active=20, objective="dtc", seed=3, em_starts=3).fit(X, y)
    assert three.log_marginal_likelihood() >= one.log_marginal_likelihood()
    refit = SparseGP(n_active=20, objective="dtc", optimize=False, params=three.params_)
    refit.fit(X, y, active=three.active_)
    assert refit.log_marginal_likelihood() == pytest.approx(three.log_marginal_likelihood(),
                                                           rel=1e-10)
    with pytest.raises(ValueError, match="em_starts >= 1"):
        SparseGP(em_starts=0)
