"""One-point prediction of several independent SparseGPs at once (the control-loop hot path)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .sparse import SparseGP

__all__ = ["StackedPredictor"]


class StackedPredictor:
    """Mean and std of p fitted SparseGPs (same input size d) at one shared input.

    Equivalent to calling each GP's :meth:`SparseGP.predict_one`, but in a handful of NumPy
    operations on (p, M, d) arrays instead of p times as many, so its cost barely grows with p.
    GPs with fewer than M = max m active points are padded with far-away points whose weights
    are zero. It is a snapshot: rebuild it after the GPs change (fit, update).

    Args:
        gps: Fitted SparseGPs with the same input size d and at least one active point each.

    Raises:
        ValueError: If a GP is unfitted or empty, or the GPs differ in d.
    """

    def __init__(self, gps: Sequence[SparseGP]) -> None:
        caches = [gp._build_cache(inverses=True) for gp in gps]  # noqa: SLF001 (same package)
        dims = {c.Za.shape[1] for c in caches}
        if not caches or len(dims) != 1 or min(c.m for c in caches) == 0:
            raise ValueError(f"StackedPredictor needs fitted, non-empty GPs of one input size, "
                             f"got sizes {[c.Za.shape for c in caches]}")
        p, M, d = len(caches), max(c.m for c in caches), dims.pop()
        self.m = M
        self.Za = np.full((p, M, d), 1e100)  # padding: exp(-huge) = 0 exactly
        self.P = np.zeros((p, 2 * M + 1, M))
        for j, c in enumerate(caches):
            m = c.m
            self.Za[j, :m] = c.Za
            self.P[j, 0, :m] = c.P[0]
            self.P[j, 1 : m + 1, :m] = c.P[1 : m + 1]
            self.P[j, M + 1 : M + 1 + m, :m] = c.P[m + 1 :]
        self.inv_ls = np.stack([c.inv_ls for c in caches])[:, None, :]  # (p, 1, d)
        self.signal_var = np.array([c.signal_var for c in caches])  # (p,)

    def predict_one(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and latent stds, each shape (p,), at one input ``x`` of shape (d,) (unchecked)."""
        diff = self.Za - x * self.inv_ls
        e = np.exp(-0.5 * np.einsum("pij,pij->pi", diff, diff))
        v = np.matmul(self.P, e[:, :, None])[..., 0]  # (p, 2M+1): BLAS, unlike einsum
        m = self.m
        a, b = v[:, 1 : m + 1], v[:, m + 1 :]
        var = self.signal_var - np.einsum("pi,pi->p", a, a) + np.einsum("pi,pi->p", b, b)
        return v[:, 0], np.sqrt(np.maximum(var, 0.0))
