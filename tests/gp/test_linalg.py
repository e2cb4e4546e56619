"""Cholesky helpers: rank-one up/downdates, row/column append and delete, jitter fallback."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gp_ctc.errors import NumericalError
from gp_ctc.gp.linalg import CholeskyError, chol_append, chol_delete, chol_rank1, safe_cholesky

__all__: list[str] = []


def _spd(m, seed=0):
    R = np.random.default_rng(seed).normal(size=(m, m + 4))
    return R @ R.T


@pytest.mark.parametrize("m", [1, 2, 3, 8, 40, 130])
def test_rank_one_update_and_downdate_equal_numpy_cholesky(m):
    """chol_rank1 gives numpy's Cholesky factor of A + z z^T and of A - w w^T (lower triangular,
    positive diagonal), for sizes around the cached mask's growth."""
    A = _spd(m, m)
    L = np.linalg.cholesky(A)
    rng = np.random.default_rng(m + 1)
    z = rng.normal(size=m)
    up = chol_rank1(L, z, 1.0)
    np.testing.assert_allclose(up, np.linalg.cholesky(A + np.outer(z, z)), rtol=1e-10, atol=1e-11)
    w = 0.5 * np.linalg.cholesky(A)[:, 0] * rng.uniform(0.5, 1.0)  # A - w w^T stays definite
    down = chol_rank1(L, w, -1.0)
    np.testing.assert_allclose(down, np.linalg.cholesky(A - np.outer(w, w)), rtol=1e-9,
                               atol=1e-11)
    for F in (up, down):
        assert not np.triu(F, 1).any() and np.all(np.diag(F) > 0)
    np.testing.assert_allclose(chol_rank1(up, z, -1.0), L, rtol=1e-8, atol=1e-10)


def test_rank_one_on_an_empty_factor_and_a_strided_vector():
    """m = 0 returns an empty factor; a strided update vector (a column view) works."""
    assert chol_rank1(np.zeros((0, 0)), np.zeros(0)).shape == (0, 0)
    A = _spd(6, 3)
    L = np.linalg.cholesky(A)
    Z = np.random.default_rng(4).normal(size=(6, 3))
    np.testing.assert_allclose(chol_rank1(L, Z[:, 1]), np.linalg.cholesky(A + np.outer(Z[:, 1],
                               Z[:, 1])), rtol=1e-10, atol=1e-12)


def test_indefinite_downdate_is_a_numerical_error():
    """A downdate that would make the matrix indefinite raises CholeskyError, a NumericalError
    (a RuntimeError, not numpy's LinAlgError, which is a ValueError)."""
    A = _spd(8)
    L = np.linalg.cholesky(A)
    z = np.random.default_rng(1).normal(size=8)
    with pytest.raises(CholeskyError) as info:
        chol_rank1(L, 100 * z, -1.0)
    assert isinstance(info.value, NumericalError) and not isinstance(info.value, ValueError)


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
    with pytest.raises(CholeskyError, match="Schur complement"):
        chol_append(L[:8, :8], A[8, :8], 0.0)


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


def test_safe_cholesky_failure_names_the_matrix():
    """A matrix the largest jitter cannot fix raises a NumericalError naming it."""
    with pytest.raises(NumericalError, match="M = V V.T is not positive definite"):
        safe_cholesky(-1e3 * np.eye(3), what="M = V V.T")


