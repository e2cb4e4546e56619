"""Cholesky factors with jitter fallback and triangular solves (the online factor updates are
compiled: :mod:`gp_ctc.gp.compiled`)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.linalg import blas, lapack

from ..errors import NumericalError
from .compiled import trsv_lower, trsv_lower_t

__all__ = [
    "CholeskyError",
    "safe_cholesky",
    "solve_lower",
    "solve_lower_t",
]


class CholeskyError(NumericalError):
    """A matrix that should be positive definite is not (numerically), or a triangular solve with
    a factor failed."""


def solve_lower(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``L X = B`` for lower-triangular ``L`` (m, m); ``B`` is (m,) or (m, k)."""
    if L.shape[0] == 0:
        return np.zeros_like(B, dtype=float)
    if B.ndim == 1:
        return _trsv(trsv_lower, L, B)
    if B.ndim == 2 and B.flags.c_contiguous and B.shape[1] > 64:
        # X^T L^T = B^T with B^T Fortran-ordered: no transposing copies of the big operand
        return blas.dtrsm(1.0, L, B.T, side=1, lower=1, trans_a=1).T
    return _trtrs(L, B, trans=0)


def solve_lower_t(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve ``L^T X = B`` for lower-triangular ``L`` (m, m); ``B`` is (m,) or (m, k)."""
    if L.shape[0] == 0:
        return np.zeros_like(B, dtype=float)
    if B.ndim == 1:
        return _trsv(trsv_lower_t, L, B)
    if B.ndim == 2 and B.flags.c_contiguous and B.shape[1] > 64:
        return blas.dtrsm(1.0, L, B.T, side=1, lower=1, trans_a=0).T
    return _trtrs(L, B, trans=1)


def _trsv(solve, L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One right-hand side: the compiled substitution (one call; LAPACK's wrapper costs more
    than the arithmetic at the online sizes)."""
    if b.shape[0] != L.shape[0]:
        raise ValueError(f"right-hand side of shape {b.shape} for a factor of shape {L.shape}")
    out = np.empty(L.shape[0])
    if not solve(L, b, out):
        raise CholeskyError("triangular solve failed (a zero on the diagonal)")
    return out


def _trtrs(L: np.ndarray, B: np.ndarray, trans: int) -> np.ndarray:
    """LAPACK dtrtrs with lower-triangular ``L``, ``op(L) X = B``. A C-ordered ``L`` (the
    online factors) is passed as its Fortran-ordered transpose, an upper factor, so LAPACK
    does not copy it on every call."""
    if L.flags.c_contiguous and not L.flags.f_contiguous:
        X, info = lapack.dtrtrs(L.T, B, lower=0, trans=1 - trans)
    else:
        X, info = lapack.dtrtrs(L, B, lower=1, trans=trans)
    if info != 0:
        raise CholeskyError(f"triangular solve failed (info={info})")
    return X


def _potrf(A: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of ``A`` or None when LAPACK reports it is not positive definite."""
    if A.shape[0] == 0:
        return np.zeros((0, 0))
    c, info = lapack.dpotrf(A, lower=1, clean=1)
    return c if info == 0 else None


WARN_JITTER = 1e-8
"""Relative jitter (of the mean diagonal) above which :func:`safe_cholesky` warns."""


def safe_cholesky(
    A: np.ndarray, *, what: str = "K_I", max_tries: int = 12
) -> tuple[np.ndarray, float]:
    """Lower Cholesky factor of a symmetric matrix, adding diagonal jitter only if needed.

    Jitter starts at ``1e-10 * mean(diag(A))`` and grows tenfold per failed attempt. A
    ``RuntimeWarning`` names the matrix and the jitter finally used when it exceeds
    ``1e-8 * mean(diag(A))``: below that the change is far under the noise of any GP built on
    the factor, and the optimiser's trial steps hit such near-singular K_I routinely.

    Args:
        A: Symmetric positive (semi-)definite matrix, shape (m, m).
        what: Name of the matrix for the warning.
        max_tries: Number of jitter levels tried before giving up.

    Returns:
        ``(L, jitter)`` with ``L @ L.T == A + jitter * I``, L of shape (m, m).

    Raises:
        CholeskyError: If ``A`` holds NaN or inf (LAPACK would return a NaN factor without
            complaint), or if even the largest jitter does not make it positive definite.
    """
    if not np.isfinite(A).all():
        raise CholeskyError(f"{what} contains NaN or inf")
    L = _potrf(A)
    if L is not None:
        return L, 0.0
    scale = float(np.mean(np.diag(A))) if A.shape[0] else 1.0
    if not np.isfinite(scale) or scale <= 0.0:
        scale = 1.0
    jitter = 1e-10 * scale
    eye = np.eye(A.shape[0])
    for _ in range(max_tries):
        L = _potrf(A + jitter * eye)
        if L is not None:
            if jitter > WARN_JITTER * scale:
                warnings.warn(
                    f"Cholesky factorisation of {what} failed; added jitter {jitter:.3g} to its "
                    "diagonal (near-duplicate inputs or very long lengthscales?)",
                    RuntimeWarning,
                    stacklevel=3,
                )
            return L, jitter
        jitter *= 10.0
    raise CholeskyError(f"{what} is not positive definite even with jitter {jitter / 10:.3g}")
