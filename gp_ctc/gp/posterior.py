"""Projected-process (DTC) posterior as pure functions: build the factors, predict from them."""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from .kernel import rbf
from .linalg import safe_cholesky, solve_lower, solve_lower_t

__all__ = ["BLOCK_COLUMNS", "Posterior", "build_posterior", "column_blocks", "posterior_factors",
           "posterior_from_factors", "predict_posterior"]

BLOCK_COLUMNS = 2048
"""Columns of one block when an m x n matrix (K_uf, V, the gradient's G_uf * K_uf) is formed
block by block, so that the temporaries stay in cache. Measured (docs/gp-notes.md, round 16): an
evaluation at n = 8,000, m = 50 took 22 ms formed whole, 12.5 ms in blocks; blocks of 1 MiB
(436 columns at m = 300) made a fit at m = 300 1.7x slower, blocks of 2,048 columns did not."""


def column_blocks(n: int) -> Iterator[slice]:
    """Slices of :data:`BLOCK_COLUMNS` consecutive columns (the last one shorter) covering n."""
    return (slice(i, i + BLOCK_COLUMNS) for i in range(0, n, BLOCK_COLUMNS))


class Posterior(NamedTuple):
    """Everything prediction needs (m active points, d inputs).

    With ``A = sigma^2 K_I + K_{I,.} K_{I,.}^T``: ``mean(x) = k^T alpha`` and
    ``var(x) = s - |L^-1 k|^2 + sigma^2 |L_A^-1 k|^2`` where ``L = chol(K_I + jitter I)`` and
    ``L_A = chol(A) = L L_M``.
    """

    Xa: np.ndarray  # (m, d) active inputs
    lengthscales: np.ndarray  # (d,)
    signal_var: float
    noise_var: float
    L: np.ndarray  # (m, m) chol(K_I + jitter I)
    LA: np.ndarray  # (m, m) chol(sigma^2 K_I + K_{I,.} K_{I,.}^T)
    alpha: np.ndarray  # (m,) A^-1 K_{I,.} y
    jitter: float


class Factors(NamedTuple):
    """Intermediate Nystrom factors on the training data (shapes for m active, n data)."""

    L: np.ndarray  # (m, m)
    jitter: float
    V: np.ndarray  # (m, n) L^-1 K_{I,.}
    LM: np.ndarray  # (m, m) chol(V V^T + sigma^2 I)
    beta: np.ndarray  # (m,) LM^-1 V y
    Kuf: np.ndarray  # (m, n) K_{I,.}


def posterior_factors(
    X: np.ndarray, y: np.ndarray, Xa: np.ndarray, params: dict, jitter: float | None = None
) -> Factors:
    """Nystrom factors ``L, V, L_M, beta`` of the PP approximation, O(n m^2) time, O(n m) memory.

    Args:
        X: Training inputs, shape (n, d).
        y: Targets, shape (n,).
        Xa: Active inputs, shape (m, d).
        params: ``{"lengthscales": (d,), "signal_var": s, "noise_var": s2}``.
        jitter: Fixed diagonal jitter for K_I; None means "only if the factorisation fails".

    Returns:
        The factors.
    """
    ls, sf2, sn2 = params["lengthscales"], params["signal_var"], params["noise_var"]
    Kuu = rbf(Xa, Xa, ls, sf2)
    if jitter is None:
        L, jitter = safe_cholesky(Kuu)
    else:
        L, extra = safe_cholesky(Kuu + jitter * np.eye(len(Xa)))
        jitter += extra
    m, n = len(Xa), len(X)
    Kuf, V = np.empty((m, n)), np.empty((m, n))
    M, Vy = np.zeros((m, m)), np.zeros(m)
    for s in column_blocks(n):  # in blocks: their temporaries stay in cache
        Kuf[:, s] = K = rbf(Xa, X[s], ls, sf2)
        V[:, s] = Vb = solve_lower(L, K)
        M += Vb @ Vb.T
        Vy += Vb @ y[s]
    M[np.diag_indices_from(M)] += sn2
    LM, _ = safe_cholesky(M, what="M = V V^T + noise_var I")
    beta = solve_lower(LM, Vy)
    return Factors(L, jitter, V, LM, beta, Kuf)


def build_posterior(
    X: np.ndarray, y: np.ndarray, Xa: np.ndarray, params: dict, jitter: float | None = None
) -> Posterior:
    """PP posterior from data and an active set (see :func:`posterior_factors` for arguments)."""
    return posterior_from_factors(posterior_factors(X, y, Xa, params, jitter), Xa, params)


def posterior_from_factors(f: Factors, Xa: np.ndarray, params: dict) -> Posterior:
    """PP posterior from already computed factors of the active inputs ``Xa`` (m, d)."""
    LA = f.L @ f.LM
    alpha = solve_lower_t(f.L, solve_lower_t(f.LM, f.beta))
    return Posterior(
        Xa.copy(),
        np.asarray(params["lengthscales"], float).copy(),
        float(params["signal_var"]),
        float(params["noise_var"]),
        f.L,
        LA,
        alpha,
        f.jitter,
    )


def predict_posterior(
    post: Posterior, Xs: np.ndarray, return_var: bool = True, chunk: int = 20000
) -> tuple[np.ndarray, np.ndarray | None]:
    """Latent mean and variance (noise excluded) at test inputs.

    Args:
        post: Posterior.
        Xs: Test inputs, shape (ns, d).
        return_var: Also compute the variance.
        chunk: Test points per block (bounds memory to O(chunk * m)).

    Returns:
        ``(mean, var)`` of shapes (ns,), (ns,); ``var`` is None unless requested.
    """
    ns = len(Xs)
    mean = np.empty(ns)
    var = np.empty(ns) if return_var else None
    if len(post.alpha) == 0:  # no active points: the prior
        mean[:] = 0.0
        if var is not None:
            var[:] = post.signal_var
        return mean, var
    for start in range(0, ns, chunk):
        sl = slice(start, min(ns, start + chunk))
        Ks = rbf(post.Xa, Xs[sl], post.lengthscales, post.signal_var)
        mean[sl] = post.alpha @ Ks
        if var is not None:
            a = solve_lower(post.L, Ks)
            b = solve_lower(post.LA, Ks)
            v = post.signal_var - np.einsum("ij,ij->j", a, a)
            v += post.noise_var * np.einsum("ij,ij->j", b, b)
            var[sl] = np.maximum(v, 0.0)
    return mean, var
