"""The Cholesky factorisation with its jitter fallback (the factor updates are compiled:
tests/gp/test_compiled.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gp_ctc.errors import NumericalError
from gp_ctc.gp.linalg import safe_cholesky

__all__: list[str] = []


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


