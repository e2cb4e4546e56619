"""The compiled kernels against dense NumPy / SciPy references: triangular solves, rank-one
Cholesky up- and downdates, the online window's entry, an insertion and a deletion, the stacked
means, a posterior's mean and variance at one input, and the one-point features."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_triangular

from gp_ctc.gp.compiled import (
    appended_factors,
    chol_delete_into,
    chol_rank1_inplace,
    deleted_lm,
    insertion_row,
    periodic_features,
    rbf_column,
    refactor_columns,
    solve_factored,
    trsv_lower,
    trsv_lower_t,
    window_entry,
)
from gp_ctc.gp.compiled_point import inverse_point, stack_write, stacked_means
from gp_ctc.learning.dataset import _periodic

__all__: list[str] = []


def _factor(m: int, seed: int = 0) -> np.ndarray:
    R = np.random.default_rng(seed).normal(size=(m, m + 4))
    return np.linalg.cholesky(R @ R.T)


@pytest.mark.parametrize("order", ["C", "F"])
@pytest.mark.parametrize("m", [1, 7, 60])
def test_triangular_solves_equal_scipy_in_either_memory_order(m, order):
    """L x = b and Lᵀ x = b agree with scipy's solve_triangular to 1e-12 relative, for C- and
    Fortran-ordered factors, and in place (out is b)."""
    L = np.asarray(_factor(m, m), order=order)
    b = np.random.default_rng(1).normal(size=m)
    out = np.empty(m)
    assert trsv_lower(L, b, out)
    np.testing.assert_allclose(out, solve_triangular(L, b, lower=True), rtol=1e-12, atol=1e-14)
    assert trsv_lower_t(L, b, out)
    np.testing.assert_allclose(out, solve_triangular(L, b, lower=True, trans=1), rtol=1e-12, atol=1e-14)
    inplace = b.copy()
    assert trsv_lower(L, inplace, inplace)
    np.testing.assert_allclose(inplace, solve_triangular(L, b, lower=True), rtol=1e-12, atol=1e-14)


def test_a_zero_pivot_is_reported_not_divided_by():
    L = _factor(5)
    L[2, 2] = 0.0
    out = np.empty(5)
    assert not trsv_lower(L, np.ones(5), out)
    assert not trsv_lower_t(L, np.ones(5), out)


def test_factored_solve_is_the_inverse_of_l_m_lt():
    """solve_factored(L, L_M, b) = (L M Lᵀ)⁻¹ b with M = L_M L_Mᵀ (dense solve)."""
    L, LM = _factor(12, 1), _factor(12, 2)
    A = L @ LM @ LM.T @ L.T
    b = np.random.default_rng(3).normal(size=12)
    out = np.empty(12)
    assert solve_factored(L, LM, b, out)
    np.testing.assert_allclose(A @ out, b, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("m", [1, 3, 50, 130])
def test_rank_one_update_then_downdate_equal_numpy_cholesky(m):
    """The LINPACK rotations give numpy's factor of A + x xᵀ, then of (A + x xᵀ) − w wᵀ, to
    1e-9 relative; lower triangular with a positive diagonal; x is scratch."""
    L = _factor(m, m)
    A = L @ L.T
    rng = np.random.default_rng(m)
    x = rng.normal(size=m)
    w = 0.5 * L[:, 0] * rng.uniform(0.5, 1.0)
    F = L.copy()
    assert chol_rank1_inplace(F, x.copy(), 1.0)
    np.testing.assert_allclose(F, np.linalg.cholesky(A + np.outer(x, x)), rtol=1e-9, atol=1e-11)
    assert chol_rank1_inplace(F, w.copy(), -1.0)
    want = np.linalg.cholesky(A + np.outer(x, x) - np.outer(w, w))
    np.testing.assert_allclose(F, want, rtol=1e-9, atol=1e-11)
    assert not np.triu(F, 1).any() and np.all(np.diag(F) > 0)


def test_an_indefinite_downdate_returns_false():
    L = _factor(8)
    z = 100 * np.random.default_rng(1).normal(size=8)
    assert not chol_rank1_inplace(L.copy(), z, -1.0)


@pytest.mark.parametrize("full", [False, True])
def test_window_entry_equals_its_dense_definition(full):
    """window_entry's outputs against the formulas: k = k_I(x), v = L⁻¹k, the prediction
    error |y − k·α|, L_M' L_M'ᵀ = L_M L_Mᵀ + v vᵀ (− v_old v_oldᵀ when the window is full),
    b' = b + k y (− k_old y_old), and the window buffers written at the slot."""
    rng = np.random.default_rng(4)
    m, d, w, slot = 9, 3, 6, 2
    Xa, x, y = rng.normal(size=(m, d)), rng.normal(size=d), 0.7
    ls, sf2 = np.array([0.8, 1.3, 2.0]), 1.7
    alpha, b = rng.normal(size=m), rng.normal(size=m)
    L, LM = _factor(m, 5), 3.0 * _factor(m, 6)
    Kbuf, Xw, yw = rng.normal(size=(m, w)), rng.normal(size=(w, d)), rng.normal(size=w)
    valid = np.zeros(w, dtype=bool)
    k_old, y_old = Kbuf[:, slot].copy(), yw[slot]
    k, v, LM_new, b_new = np.empty(m), np.empty(m), np.empty((m, m)), np.empty(m)
    err, ok = window_entry(x, y, Xa, 1.0 / ls, sf2, alpha, L, LM, b, Kbuf, Xw, yw, valid, slot,
                           full, k, v, LM_new, b_new)
    k_want = sf2 * np.exp(-0.5 * (((Xa - x) / ls) ** 2).sum(axis=1))
    v_want = solve_triangular(L, k_want, lower=True)
    M_want = LM @ LM.T + np.outer(v_want, v_want)
    b_want = b + k_want * y
    if full:
        v_old = solve_triangular(L, k_old, lower=True)
        M_want -= np.outer(v_old, v_old)
        b_want -= k_old * y_old
    assert ok
    np.testing.assert_allclose(k, k_want, rtol=1e-13)
    np.testing.assert_allclose(v, v_want, rtol=1e-11, atol=1e-13)
    assert err == pytest.approx(abs(y - k_want @ alpha), rel=1e-12)
    np.testing.assert_allclose(LM_new, np.linalg.cholesky(M_want), rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(b_new, b_want, rtol=1e-13)
    np.testing.assert_array_equal(Kbuf[:, slot], k)
    np.testing.assert_array_equal(Xw[slot], x)
    assert yw[slot] == y and valid[slot] and valid.sum() == 1


def test_window_entry_without_active_points_only_fills_the_window():
    Xw, yw, valid = np.zeros((4, 2)), np.zeros(4), np.zeros(4, dtype=bool)
    empty = np.zeros((0, 0))
    err, ok = window_entry(np.array([1.0, 2.0]), 3.0, np.zeros((0, 2)), np.ones(2), 1.0,
                           np.zeros(0), empty, empty, np.zeros(0), np.zeros((0, 4)), Xw, yw, valid,
                           1, False, np.zeros(0), np.zeros(0), empty, np.zeros(0))
    assert ok and math.isinf(err)
    assert Xw[1].tolist() == [1.0, 2.0] and yw[1] == 3.0 and valid.tolist() == [False, True, False, False]


def _rbf(A: np.ndarray, B: np.ndarray, ls: np.ndarray, sf2: float) -> np.ndarray:
    return sf2 * np.exp(-0.5 * ((((A[:, None] - B[None]) / ls) ** 2).sum(-1)))


@pytest.mark.parametrize("m", [0, 1, 8])
def test_an_insertion_gives_the_factors_of_the_grown_active_set(m):
    """insertion_row + appended_factors against the dense definition after the insertion of x
    (and b' = [b, k(x, W)·y_W]):
    L' = chol(K_{I+x} + jitter), V' = L'⁻¹ K_{I+x, W} (0 at invalid window slots),
    L_M' = chol(V' V'ᵀ + s² I), and the new row of V' itself."""
    rng = np.random.default_rng(7)
    d, w, ls, sf2, sn2, jitter = 2, 12, np.array([0.9, 1.4]), 1.3, 0.05, 1e-8
    Xa, Xw, x = rng.normal(size=(m, d)), rng.normal(size=(w, d)), rng.normal(size=d)
    valid = np.ones(w, dtype=bool)
    valid[[3, 9]] = False

    def factors(X):
        L = np.linalg.cholesky(_rbf(X, X, ls, sf2) + jitter * np.eye(len(X)))
        Kuf = _rbf(X, Xw, ls, sf2) * valid
        V = solve_triangular(L, Kuf, lower=True)
        return L, np.linalg.cholesky(V @ V.T + sn2 * np.eye(len(X))), Kuf, V

    L, LM, Kuf, _ = factors(Xa)
    l_row = solve_triangular(L, _rbf(Xa, x[None], ls, sf2)[:, 0], lower=True) if m else np.zeros(0)
    kjj = sf2 + jitter
    cond = kjj - l_row @ l_row
    yw, b = rng.normal(size=w), Kuf @ rng.normal(size=w)
    kW, v, scratch, b_out = np.empty(w), np.empty(w), np.empty(m), np.empty(m + 1)
    assert insertion_row(x, Xw, 1.0 / ls, sf2, valid, L, l_row, Kuf, cond, yw, b, kW, v, b_out,
                         scratch)
    L_out, LM_out = np.empty((m + 1, m + 1)), np.empty((m + 1, m + 1))
    assert appended_factors(L, LM, l_row, kjj, Kuf, v, sn2, L_out, LM_out, scratch)
    L_want, LM_want, _, V_want = factors(np.vstack([Xa, x]))
    np.testing.assert_allclose(kW, _rbf(x[None], Xw, ls, sf2)[0] * valid, rtol=1e-13)
    np.testing.assert_allclose(v, V_want[m], rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(b_out, np.append(b, kW @ yw), rtol=1e-13)
    np.testing.assert_allclose(L_out, L_want, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(LM_out, LM_want, rtol=1e-9, atol=1e-11)


def test_an_appended_factor_that_is_not_positive_definite_is_reported():
    """A Schur complement ≤ 0 (here the new L row longer than kjj allows) returns False."""
    L = _factor(3)
    ok = appended_factors(L, L, np.full(3, 2.0), 1.0, np.zeros((3, 4)), np.zeros(4), 0.1,
                          np.empty((4, 4)), np.empty((4, 4)), np.empty(3))
    assert not ok


@pytest.mark.parametrize("m", [2, 3, 9])
def test_a_deletion_gives_the_factors_of_the_shrunk_active_set(m):
    """chol_delete_into and deleted_lm against the dense definition: with point i removed,
    L' = chol(K' ), the factor of K without row and column i, and L_M' = L'⁻¹ chol(A'), A' = A
    without row and column i (A = L M Lᵀ), i.e. chol(M') with M' = L'⁻¹ A' L'⁻ᵀ."""
    K = _factor(m, 3) @ _factor(m, 3).T
    L = np.linalg.cholesky(K)
    LM = _factor(m, 4)
    A = L @ LM @ LM.T @ L.T
    for i in range(m):
        keep = np.delete(np.arange(m), i)
        L_new, LM_new, x = np.full((m - 1, m - 1), 9.0), np.full((m - 1, m - 1), 9.0), np.empty(m)
        assert chol_delete_into(L, i, L_new, x)
        np.testing.assert_allclose(L_new, np.linalg.cholesky(K[np.ix_(keep, keep)]), rtol=1e-10,
                                   atol=1e-12)
        assert deleted_lm(L, LM, i, L_new, np.empty((m, m)), LM_new, x)
        M_new = solve_triangular(L_new, solve_triangular(L_new, A[np.ix_(keep, keep)],
                                                         lower=True).T, lower=True)
        np.testing.assert_allclose(LM_new, np.linalg.cholesky(M_new), rtol=1e-9, atol=1e-11)


def test_a_deletion_with_a_zero_pivot_is_reported():
    """A shrunk L with a zero on its diagonal makes deleted_lm return False."""
    L, LM = _factor(3), _factor(3, 1)
    L_new = np.linalg.cholesky(L[1:, 1:] @ L[1:, 1:].T)
    L_new[1, 1] = 0.0
    assert not deleted_lm(L, LM, 0, L_new, np.empty((3, 3)), np.empty((2, 2)), np.empty(3))


def test_refactor_columns_fill_the_kernel_block_and_accumulate_m():
    """Two chunks of window columns give Kbuf[:m, cols] = k(Xa, Xw[cols]) and
    M = s² I + V Vᵀ, V = L⁻¹ K_uf, as the dense formulas; other columns stay untouched."""
    rng = np.random.default_rng(11)
    m, d, w, ls, sf2, sn2 = 6, 3, 10, np.array([0.7, 1.2, 2.0]), 1.4, 0.03
    Xa, Xw = rng.normal(size=(m, d)), rng.normal(size=(w, d))
    L = np.linalg.cholesky(_rbf(Xa, Xa, ls, sf2) + 1e-8 * np.eye(m))
    cols = np.array([0, 2, 3, 5, 8, 9])
    Kbuf, M = np.full((m + 2, w), 7.0), sn2 * np.eye(m)
    for part in (cols[:4], cols[4:]):
        assert refactor_columns(Xa, Xw, part, 1.0 / ls, sf2, L, Kbuf, M, np.empty(m))
    K = _rbf(Xa, Xw[cols], ls, sf2)
    V = solve_triangular(L, K, lower=True)
    np.testing.assert_allclose(Kbuf[:m, cols], K, rtol=1e-13)
    assert (np.delete(Kbuf[:m], cols, axis=1) == 7.0).all() and (Kbuf[m:] == 7.0).all()
    np.testing.assert_allclose(M, V @ V.T + sn2 * np.eye(m), rtol=1e-11, atol=1e-13)


def test_stacked_means_equal_the_kernel_sums():
    """stack_write + stacked_means give sum_i sf2 α_i k(x, X_i) per posterior, with padded
    rows contributing nothing."""
    rng = np.random.default_rng(7)
    d, M = 4, 10
    posts = [(rng.normal(size=(m, d)), rng.uniform(0.5, 2.0, d), rng.uniform(0.5, 3.0), rng.normal(size=m))
             for m in (10, 6, 1)]
    Z, W, scale = np.empty((3, M, d)), np.empty((3, M)), np.empty((3, d))
    for j, (Xa, ls, sf2, alpha) in enumerate(posts):
        stack_write(Z, W, scale, j, Xa, 1.0 / ls, alpha, sf2, 1e100)
    x, out = rng.normal(size=d), np.empty(3)
    stacked_means(Z, W, scale, x, out)
    for j, (Xa, ls, sf2, alpha) in enumerate(posts):
        k = np.empty(len(alpha))
        rbf_column(x, Xa, 1.0 / ls, 1.0, k)
        assert out[j] == pytest.approx(sf2 * k @ alpha, rel=1e-12)
        np.testing.assert_allclose(k, np.exp(-0.5 * (((Xa - x) / ls) ** 2).sum(1)), rtol=1e-13)


@pytest.mark.parametrize("m", [1, 7, 40])
def test_inverse_point_equals_the_dense_posterior_at_one_input(m):
    """inverse_point on a posterior's inverse rows gives the dense PP mean and latent variance
    (eq. 23-24), for strided inputs too."""
    from gp_ctc.gp import build_posterior
    from gp_ctc.gp.posterior import predict_posterior
    from gp_ctc.gp.predictor import inverse_rows

    rng = np.random.default_rng(m)
    d = 3
    X = rng.uniform(-2.0, 2.0, (200, d))
    y = np.sin(X).sum(axis=1) + 0.1 * rng.normal(size=200)
    params = {"lengthscales": np.array([0.8, 1.3, 2.0]), "signal_var": 1.7, "noise_var": 0.02}
    post = build_posterior(X, y, X[:m], params)
    PT = np.ascontiguousarray(inverse_rows(post).T)
    Za = np.asfortranarray(post.Xa / post.lengthscales)  # any layout
    Xs = rng.uniform(-3.0, 3.0, (5, 2 * d))[:, ::2]  # strided rows
    mean, var = predict_posterior(post, Xs, True)
    for x, mu, v in zip(Xs, mean, var, strict=True):
        got_mu, got_var = inverse_point(x, Za, 1.0 / post.lengthscales, PT, post.signal_var)
        assert got_mu == pytest.approx(mu, rel=1e-9, abs=1e-12)
        assert got_var == pytest.approx(v, rel=1e-7, abs=1e-10)


def test_periodic_features_of_one_state_equal_the_batch_map():
    rng = np.random.default_rng(8)
    q, dq, ddq = rng.normal(size=(3, 5))
    out = np.empty(20)
    periodic_features(q, dq, ddq, out)
    np.testing.assert_allclose(out, _periodic(q, dq, ddq), rtol=1e-15, atol=1e-16)
