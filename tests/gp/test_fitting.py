"""Batch fitting: multi-start pilots, EM alternation, given sets and parameters, failures."""

from __future__ import annotations

import numpy as np
import pytest
from gp_reference import smooth_data

from gp_ctc.errors import NumericalError
from gp_ctc.gp import FitOptions, SparseGP, fitting, hyper
from gp_ctc.gp.objective import objective_value

__all__: list[str] = []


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
    single = SparseGP(30, objective="dtc", fitting=FitOptions(multi_start=False), seed=0).fit(X, y)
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
    three = SparseGP(n_active=20, objective="dtc", seed=3, fitting=FitOptions(em_starts=3)).fit(X, y)
    assert three.log_marginal_likelihood() >= one.log_marginal_likelihood()
    refit = SparseGP(n_active=20, objective="dtc", optimize=False, params=three.params_)
    refit.fit(X, y, active=three.active_)
    assert refit.log_marginal_likelihood() == pytest.approx(three.log_marginal_likelihood(),
                                                           rel=1e-10)


def test_pilot_starts_are_ranked_by_their_pilot_objective():
    """pilot_starts returns the requested number of starts, best pilot first: the first equals
    the best of all nine pilots re-run on the same subset and set."""
    X, y, _, _ = _noisy_problem(2, n=400)
    bounds = fitting.search_bounds(X, y, None)
    starts = fitting.pilot_starts(X, y, 15, None, "dtc", bounds, 3, np.random.default_rng(0))
    assert len(starts) == 3
    rng = np.random.default_rng(0)  # replay the subset and the random set the pilots used
    sub = rng.choice(len(X), size=min(fitting.PILOT_POINTS, len(X)), replace=False)
    Xa = X[sub][rng.choice(len(sub), size=15, replace=False)]
    values = [hyper.optimize_params(X[sub], y[sub], Xa, s, "dtc", fitting.PILOT_ITERS, bounds)
              for s in hyper.init_candidates(X, y)]
    best = max(values, key=lambda v: v[1])[0]
    np.testing.assert_allclose(starts[0]["lengthscales"], best["lengthscales"], rtol=1e-12)


def test_em_improves_the_objective_and_keeps_the_noise_floor():
    """EM fitting raises the objective above its start and keeps noise_var above the floor."""
    X, y = smooth_data(300, 2, 8, noise=0.0)
    start = SparseGP(n_active=15, optimize=False).fit(X, y)
    gp = SparseGP(n_active=15).fit(X, y)
    assert gp.log_marginal_likelihood() > start.log_marginal_likelihood()
    assert gp.params_["noise_var"] >= 1e-6 * np.var(y) * (1 - 1e-9)
    assert set(gp.params_) == {"lengthscales", "signal_var", "noise_var"}
    assert gp.params_["lengthscales"].shape == (2,)


def test_one_em_round_equals_select_then_optimise():
    """max_em_rounds = 1 is one selection under the start and one optimisation on that set."""
    X, y = smooth_data(250, 2, 3)
    opts = FitOptions(multi_start=False, max_em_rounds=1, maxiter=30)
    gp = SparseGP(n_active=12, fitting=opts).fit(X, y)
    start = hyper.init_params(X, y)
    idx = fitting.select_active(X, y, 12, start, "max_error", np.random.default_rng(0))
    params, value = hyper.optimize_params(X, y, X[idx], start, "vfe", 30, hyper.log_bounds(X, y))
    np.testing.assert_array_equal(gp.active_, idx)
    np.testing.assert_allclose(gp.params_["lengthscales"], params["lengthscales"], rtol=1e-12)
    assert gp.log_marginal_likelihood() == pytest.approx(value, rel=1e-10)


def test_a_pilot_uses_at_most_pilot_max_active_random_points(monkeypatch):
    """m = 300 on 400 points: every pilot runs on PILOT_MAX_ACTIVE (100) random active inputs
    drawn from its subset; a given active set is used whole."""
    X, y, _, _ = _noisy_problem(3, n=400)
    sizes = []
    optimize = hyper.optimize_params

    def recorded(X_, y_, Xa, *args, **kwargs):
        sizes.append(len(Xa))
        return optimize(X_, y_, Xa, *args, **kwargs)

    monkeypatch.setattr(hyper, "optimize_params", recorded)
    bounds = fitting.search_bounds(X, y, None)
    fitting.pilot_starts(X, y, 300, None, "vfe", bounds, 1, np.random.default_rng(0))
    assert sizes == [fitting.PILOT_MAX_ACTIVE] * len(hyper.init_candidates(X, y))
    sizes.clear()
    fitting.pilot_starts(X, y, 300, np.arange(150), "vfe", bounds, 1, np.random.default_rng(0))
    assert set(sizes) == {150}


@pytest.mark.parametrize(("screen", "min_active"), [(True, 12), (False, 12), (True, 13)])
def test_a_selection_that_lowers_the_objective_ends_em_before_its_optimisation(screen, min_active,
                                                                               monkeypatch):
    """Round 2's selection (forced here to the m points nearest one corner) lowers the objective
    at round 1's hyperparameters: with em_screen the fit stops there, after one optimisation,
    and keeps round 1's set; without it, or with fewer active points than
    SCREEN_MIN_ACTIVE, that round is optimised too (and, not better, ends EM)."""
    X, y = smooth_data(300, 2, 5)
    m, rng = 12, np.random.default_rng(0)
    monkeypatch.setattr(fitting, "SCREEN_MIN_ACTIVE", min_active)
    screened = screen and m >= min_active
    corner = np.argsort(np.linalg.norm(X - X.min(axis=0), axis=1))[:m]
    greedy = fitting.select_active
    calls = {"select": 0, "optimize": 0}

    def select(X_, y_, m_, params, selection, rng_):
        calls["select"] += 1
        return greedy(X_, y_, m_, params, selection, rng_) if calls["select"] == 1 else corner

    optimize = hyper.optimize_params

    def counted(*args, **kwargs):
        calls["optimize"] += 1
        return optimize(*args, **kwargs)

    monkeypatch.setattr(fitting, "select_active", select)
    monkeypatch.setattr(hyper, "optimize_params", counted)
    start = hyper.init_params(X, y)
    opts = FitOptions(multi_start=False, max_em_rounds=3, maxiter=30, em_screen=screen)
    idx, params = fitting.em_fit(X, y, m, start, selection="max_error", objective="vfe",
                                 optimize=True, options=opts, bounds=hyper.log_bounds(X, y), rng=rng)
    first = greedy(X, y, m, start, "max_error", np.random.default_rng(0))
    first_params, best = optimize(X, y, X[first], start, "vfe", 30, hyper.log_bounds(X, y))
    assert objective_value(X, y, X[corner], first_params, "vfe") < best  # the premise
    assert calls["optimize"] == (1 if screened else 2)  # unscreened: optimised, not better, stop
    if screened:
        np.testing.assert_array_equal(idx, first)
        np.testing.assert_allclose(params["lengthscales"], first_params["lengthscales"], rtol=1e-12)


def test_fixed_params_and_given_active_set_do_not_move():
    """With optimize=False, params and a given active set, nothing is changed by fit."""
    X, y = smooth_data(100, 2, 9)
    P2 = {"lengthscales": np.array([0.6, 0.9]), "signal_var": 1.2, "noise_var": 0.05}
    idx = np.array([5, 3, 17, 40])
    gp = SparseGP(optimize=False, params=P2).fit(X, y, active=idx)
    np.testing.assert_array_equal(gp.active_, idx)
    np.testing.assert_array_equal(gp.params_["lengthscales"], P2["lengthscales"])
    assert gp.params_["noise_var"] == P2["noise_var"]


def test_a_non_finite_objective_is_a_numerical_error(monkeypatch):
    """A fit whose objective is not finite fails with NumericalError, not a silent model."""
    X, y = smooth_data(60, 2, 1)
    monkeypatch.setattr(fitting, "objective_from_factors", lambda *args: float("nan"))
    with pytest.raises(NumericalError, match="objective of the fitted sparse GP is nan"):
        SparseGP(n_active=5, optimize=False).fit(X, y)


def test_refined_inputs_raise_the_objective_and_the_model_stays_usable():
    """refine_iters moves the active inputs off the data points, raises the objective on all
    the data (never lowers it: the data-point fit is kept otherwise), predicts better on the
    held-out function here, and the refined model still updates online."""
    X, y, Xt, ft = _noisy_problem(3, n=1500, d=4)
    plain = SparseGP(n_active=12).fit(X, y)
    refined = SparseGP(n_active=12, fitting=FitOptions(refine_iters=60)).fit(X, y)
    Xa = refined._post.Xa
    assert Xa.shape == (12, 4) and not np.isin(Xa, X).all(axis=1).any()
    assert refined.active_.tolist() == plain.active_.tolist()  # where the inputs started
    assert refined.log_marginal_likelihood() > plain.log_marginal_likelihood()
    err = [np.mean((g.predict(Xt) - ft) ** 2) for g in (plain, refined)]
    assert err[1] < err[0]
    refined.update(X[0], y[0])
    assert np.isfinite(refined.predict(Xt[:5])).all()
    with pytest.raises(Exception, match="refine_iters"):
        FitOptions(refine_iters=-1)


def test_lengthscales_capped_lowers_only_the_lengthscales_upper_bounds():
    """Each lengthscale's upper bound becomes factor × its input's std (never below its lower
    bound, never above its old upper bound); the variances' bounds stay."""
    rng = np.random.default_rng(0)
    X = rng.normal(0.0, [1.0, 10.0, 0.001], (500, 3))
    y = rng.normal(size=500)
    bounds = hyper.log_bounds(X, y)
    bounds[2] = (np.log(0.01), bounds[2][1])  # a lower bound above 2 × std of input 2
    capped = hyper.lengthscales_capped(bounds, X, 2.0)
    np.testing.assert_allclose([hi for _, hi in capped[:2]], np.log(2.0 * X.std(0)[:2]))
    assert capped[2] == (np.log(0.01), np.log(0.01))
    assert [lo for lo, _ in capped] == [lo for lo, _ in bounds] and capped[3:] == bounds[3:]
    wide = hyper.lengthscales_capped(bounds, X, 1e6)
    assert wide == [tuple(b) for b in bounds]


def test_refinement_starts_with_capped_lengthscales_and_ends_higher_than_without():
    """bench_gp.py's additive d = 6 function (n = 2,000, m = 20, DTC): refined from where EM ended,
    the lengthscales run away to 10²-10³; the capped first stage then the released one (40
    iterations each) end at a higher objective than one released stage of 80, and predict
    better."""
    def target(X):
        return (np.sin(X[:, 0]) + 0.5 * np.cos(1.5 * X[:, 1]) + np.sin(0.7 * (X[:, 2] + X[:, 3]))
                + 0.5 * np.sin(0.5 * (X[:, 4] - X[:, 5])))

    rng = np.random.default_rng(0)
    X, Xt = rng.uniform(-2.0, 2.0, (2000, 6)), rng.uniform(-2.0, 2.0, (1000, 6))
    y, ft = target(X) + 0.1 * rng.standard_normal(2000), target(Xt)
    plain = SparseGP(n_active=20, objective="dtc", seed=0).fit(X, y)
    staged = SparseGP(n_active=20, objective="dtc", seed=0, fitting=FitOptions(refine_iters=80)).fit(X, y)
    params, inputs, _ = hyper.refine_inputs(X, y, plain.active_X_, plain.params_, "dtc", 80,
                                            hyper.log_bounds(X, y))
    one_stage = objective_value(X, y, inputs, params, "dtc")
    assert np.max(params["lengthscales"]) > 5 * np.max(staged.params_["lengthscales"])
    assert staged.log_marginal_likelihood() > one_stage > plain.log_marginal_likelihood()
    err = [np.mean((g.predict(Xt) - ft) ** 2) / np.var(ft) for g in (plain, staged)]
    assert err[1] < 0.5 * err[0]
