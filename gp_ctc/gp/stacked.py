"""One-point prediction of several independent SparseGPs at once (the control-loop hot path)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .sparse import SparseGP

__all__ = ["StackedPredictor"]


class StackedPredictor:
    """Mean and std of p fitted SparseGPs with equal active-set sizes at one shared input.

    Equivalent to calling each GP's :meth:`SparseGP.predict_one`, but in a handful of NumPy
    operations on (p, m, d) arrays instead of p times as many, so its cost barely grows with p.
    It is a snapshot: rebuild it after the GPs change (fit, update).

    Args:
        gps: Fitted SparseGPs, all with the same input size d and active-set size m ≥ 1.

    Raises:
        ValueError: If the GPs are unfitted or differ in d or m.
    """

    def __init__(self, gps: Sequence[SparseGP]) -> None:
        caches = [gp._build_cache(inverses=True) for gp in gps]  # noqa: SLF001 (same package)
        shapes = {c.Za.shape for c in caches}
        if not caches or len(shapes) != 1 or caches[0].m == 0:
            raise ValueError(f"StackedPredictor needs fitted GPs of one (m, d), got {shapes}")
        self.m = caches[0].m
        self.Za = np.stack([c.Za for c in caches])  # (p, m, d)
        self.inv_ls = np.stack([c.inv_ls for c in caches])[:, None, :]  # (p, 1, d)
        self.P = np.stack([c.P for c in caches])  # (p, 2m + 1, m)
        self.signal_var = np.array([c.signal_var for c in caches])  # (p,)

    def predict_one(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and latent stds, each shape (p,), at one input ``x`` of shape (d,) (unchecked)."""
        diff = self.Za - x * self.inv_ls
        e = np.exp(-0.5 * np.einsum("pij,pij->pi", diff, diff))
        v = np.einsum("pkm,pm->pk", self.P, e)
        m = self.m
        a, b = v[:, 1 : m + 1], v[:, m + 1 :]
        var = self.signal_var - np.einsum("pi,pi->p", a, a) + np.einsum("pi,pi->p", b, b)
        return v[:, 0], np.sqrt(np.maximum(var, 0.0))
