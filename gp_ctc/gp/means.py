"""The means of several posteriors at one input, kept current one posterior at a time."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .predictor import _FAR

__all__ = ["MeanStack"]


class MeanStack:
    """Posterior means of p posteriors with one input size d, at one input: the control law's
    path (it needs no variance).

    The active inputs of every posterior, divided by ``sqrt(2)`` times its lengthscales, are
    stacked into one (p, M, d) array (M the largest active set, smaller ones padded with
    far-away points of weight zero), and the weights ``signal_var * alpha`` into (p, M, 1):
    the p means are six NumPy operations, whatever p (the sum of squares with ``einsum``: at
    (6, 100, 24) a third of the time of ``square`` then ``sum``). A posterior that
    changes (an online update of one output) is written back with :meth:`refresh`, O(m d),
    instead of rebuilding the stack.

    Args:
        terms: Per posterior ``(Xa (m, d), lengthscales (d,), signal_var, alpha (m,))``
            (:attr:`SparseGP.mean_terms_ <gp_ctc.gp.SparseGP.mean_terms_>`), one input size d.
    """

    def __init__(self, terms: Sequence[tuple]) -> None:
        terms = list(terms)
        self.p, self.d = len(terms), terms[0][0].shape[1]
        self._alloc(max(1, max(len(t[3]) for t in terms)))
        self._scale = np.ones((self.p, 1, self.d))  # 1 / (sqrt(2) lengthscales)
        for j, t in enumerate(terms):
            self.refresh(j, *t)

    def _alloc(self, M: int) -> None:
        """Buffers for M points per posterior (the present contents kept)."""
        Z, W = np.full((self.p, M, self.d), _FAR), np.zeros((self.p, M, 1))
        if hasattr(self, "_Z"):
            old = self._Z.shape[1]
            Z[:, :old], W[:, :old] = self._Z, self._W
        self._Z, self._W, self._buf = Z, W, np.empty((self.p, M, self.d))

    def refresh(self, j: int, Xa: np.ndarray, lengthscales: np.ndarray, signal_var: float,
                alpha: np.ndarray) -> None:
        """Write posterior ``j``'s mean terms (as in ``terms``) into the stack."""
        m = len(alpha)
        if m > self._Z.shape[1]:
            self._alloc(max(m, 2 * self._Z.shape[1]))
        scale = _HALF_SQRT / lengthscales
        self._scale[j, 0] = scale
        self._Z[j, :m] = Xa * scale
        self._Z[j, m:] = _FAR
        self._W[j, :m, 0] = signal_var * alpha
        self._W[j, m:] = 0.0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Means, shape (p,), at ``x`` of shape (d,) (unchecked)."""
        buf = self._buf
        np.subtract(self._Z, x * self._scale, out=buf)
        e = np.einsum("pij,pij->pi", buf, buf)  # half the squared scaled distances, (p, M)
        np.negative(e, out=e)
        np.exp(e, out=e)
        return np.matmul(e[:, None, :], self._W)[:, 0, 0]


_HALF_SQRT = math.sqrt(0.5)
