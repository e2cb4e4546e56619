"""Kernel values, kernel gradients and the Cholesky up/downdate helpers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gp_reference import dense_kernel

from gp_ctc.gp.kernel import rbf, rbf_grad_contract, rbf_grad_log, rbf_point
from gp_ctc.gp.linalg import CholeskyError, chol_append, chol_delete, chol_rank1, safe_cholesky


def _inputs(seed=0, n1=7, n2=9, d=3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n1, d)) + 5.0, rng.normal(size=(n2, d)) + 5.0, rng.uniform(
        0.5, 2.0, d)


def test_rbf_matches_direct_formula():
    """rbf and rbf_point equal the direct-difference ARD-RBF formula."""
    A, B, ls = _inputs()
    np.testing.assert_allclose(rbf(A, B, ls, 1.7), dense_kernel(A, B, ls, 1.7), rtol=1e-12)
    np.testing.assert_allclose(rbf_point(B[0], A, ls, 1.7), dense_kernel(A, B[:1], ls, 1.7)[:, 0],
                               rtol=1e-12)


def test_kernel_log_gradients_match_finite_differences():
    """rbf_grad_log equals central finite differences of rbf in log-parameters."""
    A, B, ls = _inputs(1)
    theta = np.log(np.r_[ls, 1.3])
    G = rbf_grad_log(A, B, ls, 1.3)
    h = 1e-6
    for k in range(len(theta)):
        e = np.zeros_like(theta)
        e[k] = h
        up, dn = np.exp(theta + e), np.exp(theta - e)
        fd = (rbf(A, B, up[:-1], up[-1]) - rbf(A, B, dn[:-1], dn[-1])) / (2 * h)
        np.testing.assert_allclose(G[k], fd, rtol=1e-6, atol=1e-9)


def test_gradient_contraction_equals_explicit_sum():
    """rbf_grad_contract(G*K) equals sum(G * dK/dtheta) from the explicit gradient tensor."""
    A, B, ls = _inputs(2)
    G = np.random.default_rng(3).normal(size=(len(A), len(B)))
    explicit = np.einsum("ij,kij->k", G, rbf_grad_log(A, B, ls, 0.9))
    np.testing.assert_allclose(rbf_grad_contract(G * rbf(A, B, ls, 0.9), A, B, ls), explicit,
                               rtol=1e-9)


def _spd(m, seed=0):
    R = np.random.default_rng(seed).normal(size=(m, m + 4))
    return R @ R.T


def test_rank_one_update_and_downdate():
    """chol_rank1 gives the factor of L L^T +/- z z^T and the downdate undoes the update."""
    A = _spd(8)
    L = np.linalg.cholesky(A)
    z = np.random.default_rng(1).normal(size=8)
    L2 = chol_rank1(L, z, 1.0)
    np.testing.assert_allclose(L2, np.linalg.cholesky(A + np.outer(z, z)), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(chol_rank1(L2, z, -1.0), L, rtol=1e-9, atol=1e-11)
    with pytest.raises(CholeskyError):
        chol_rank1(L, 100 * z, -1.0)


def test_append_and_delete_match_refactorisation():
    """chol_append/chol_delete equal the Cholesky factor of the grown/shrunk matrix."""
    A = _spd(9, 2)
    L = np.linalg.cholesky(A)
    np.testing.assert_allclose(chol_append(L[:8, :8], A[8, :8], A[8, 8]), L, rtol=1e-10)
    l_row = np.linalg.solve(L[:8, :8], A[8, :8])
    np.testing.assert_allclose(chol_append(L[:8, :8], A[8, :8], A[8, 8], l_row), L, rtol=1e-10)
    for i in (0, 4, 8):
        Ad = np.delete(np.delete(A, i, 0), i, 1)
        np.testing.assert_allclose(chol_delete(L, i), np.linalg.cholesky(Ad), rtol=1e-9,
                                   atol=1e-12)


def test_safe_cholesky_adds_jitter_with_warning():
    """A matrix that needs more than negligible jitter gets it with a RuntimeWarning."""
    A = np.ones((4, 4)) - 1e-6 * np.eye(4)  # indefinite: needs jitter > 1e-6
    with pytest.warns(RuntimeWarning, match="jitter"):
        L, jitter = safe_cholesky(A)
    assert jitter > 1e-6
    np.testing.assert_allclose(L @ L.T, A + jitter * np.eye(4), atol=1e-12)


def test_safe_cholesky_tiny_jitter_is_silent():
    """A merely singular matrix gets the smallest jitter and no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        L, jitter = safe_cholesky(np.ones((4, 4)))
    assert 0 < jitter <= 1e-8
    np.testing.assert_allclose(L @ L.T, np.ones((4, 4)) + jitter * np.eye(4), atol=1e-12)
