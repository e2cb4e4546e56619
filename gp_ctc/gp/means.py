"""The means of several posteriors at one input, kept current one posterior at a time."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .compiled_point import stack_write, stacked_means
from .predictor import _FAR

__all__ = ["MeanStack"]


class MeanStack:
    """Posterior means of p posteriors with one input size d, at one input: the control law's
    path (it needs no variance).

    The active inputs of every posterior, divided by ``sqrt(2)`` times its lengthscales, are
    stacked into one (p, M, d) array (M the largest active set, smaller ones padded with
    far-away points of weight zero), and the weights ``signal_var * alpha`` into (p, M): the
    p means are one compiled call (:func:`~gp_ctc.gp.compiled_point.stacked_means`; 4.6 µs against
    26 µs for the six NumPy operations it replaced, at (2, 50, 6) on this machine). A
    posterior that changes (an online update of one output) is written back with
    :meth:`refresh`, O(m d), instead of rebuilding the stack.

    Args:
        terms: Per posterior ``(Xa (m, d), lengthscales (d,), signal_var, alpha (m,))``
            (:attr:`SparseGP.mean_terms_ <gp_ctc.gp.SparseGP.mean_terms_>`), one input size d.
    """

    def __init__(self, terms: Sequence[tuple]) -> None:
        terms = list(terms)
        self.p, self.d = len(terms), terms[0][0].shape[1]
        self._alloc(max(1, max(len(t[3]) for t in terms)))
        self._scale = np.ones((self.p, self.d))  # 1 / (sqrt(2) lengthscales)
        for j, t in enumerate(terms):
            self.refresh(j, *t)

    def _alloc(self, M: int) -> None:
        """Buffers for M points per posterior (the present contents kept)."""
        Z, W = np.full((self.p, M, self.d), _FAR), np.zeros((self.p, M))
        if hasattr(self, "_Z"):
            old = self._Z.shape[1]
            Z[:, :old], W[:, :old] = self._Z, self._W
        self._Z, self._W = Z, W

    def refresh(self, j: int, Xa: np.ndarray, lengthscales: np.ndarray, signal_var: float,
                alpha: np.ndarray) -> None:
        """Write posterior ``j``'s mean terms (as in ``terms``) into the stack."""
        m = len(alpha)
        if m > self._Z.shape[1]:
            self._alloc(max(m, 2 * self._Z.shape[1]))
        stack_write(self._Z, self._W, self._scale, j, Xa, 1.0 / lengthscales, alpha,
                    float(signal_var), _FAR)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Means, shape (p,), at ``x`` of shape (d,) (unchecked)."""
        out = np.empty(self.p)
        stacked_means(self._Z, self._W, self._scale, x, out)
        return out

