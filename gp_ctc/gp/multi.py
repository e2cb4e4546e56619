"""Multi-output sparse GP: one independent :class:`SparseGP` per output column."""

from __future__ import annotations

import numpy as np

from ._checks import check_X
from .sparse import SparseGP

__all__ = ["MultiOutputSparseGP"]


class MultiOutputSparseGP:
    """Independent sparse GPs, one per column of ``Y`` (n, p); kwargs as for :class:`SparseGP`.

    Every output gets its own active set and hyperparameters; all share the constructor
    arguments (``params``, if given, applies to each output).
    """

    def __init__(self, **kwargs) -> None:
        SparseGP(**kwargs)  # validate the arguments once, early
        self.kwargs = dict(kwargs)
        self.models_: list[SparseGP] = []

    @staticmethod
    def _as_2d(Y, n: int | None = None) -> np.ndarray:
        """Targets as (n, p) float64."""
        Y = np.asarray(Y, dtype=float)
        if Y.ndim == 1:
            Y = Y[:, None]
        if Y.ndim != 2 or (n is not None and Y.shape[0] != n):
            raise ValueError(f"y has shape {Y.shape}, expected ({n}, p)")
        return Y

    def fit(self, X, Y, active=None) -> MultiOutputSparseGP:
        """Fit one model per output; ``active`` (optional) is shared by every output.

        Args:
            X: Inputs, shape (n, d).
            Y: Targets, shape (n, p) (or (n,) for p = 1).
            active: Optional active indices into X, shape (m,).

        Returns:
            self.
        """
        X = check_X(X)
        Y = self._as_2d(Y, len(X))
        self.models_ = [SparseGP(**self.kwargs).fit(X, Y[:, k], active) for k in range(Y.shape[1])]
        return self

    def _check(self) -> None:
        """Raise if there are no per-output models."""
        if not self.models_:
            raise RuntimeError("MultiOutputSparseGP is not fitted: call fit(X, Y) or "
                               "update(x, y) first")

    @property
    def n_outputs_(self) -> int:
        """Number of outputs p."""
        return len(self.models_)

    def predict(self, Xs, return_std: bool = False):
        """Means (and latent stds), each of shape (ns, p)."""
        self._check()
        outs = [g.predict(Xs, return_std=True) if return_std else g.predict(Xs)
                for g in self.models_]
        if not return_std:
            return np.column_stack(outs)
        return np.column_stack([o[0] for o in outs]), np.column_stack([o[1] for o in outs])

    def predict_one(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Mean and latent std at one input ``x`` (d,), each of shape (p,)."""
        self._check()
        res = [g.predict_one(x) for g in self.models_]
        return np.array([r[0] for r in res]), np.array([r[1] for r in res])

    def update(self, x, y) -> np.ndarray:
        """Online update of every output with one point; ``y`` has shape (p,).

        On a never-fitted model the first call fixes p. Returns a (p,) bool array telling
        which outputs inserted the point into their active set.
        """
        yv = np.atleast_1d(np.asarray(y, dtype=float))
        if yv.ndim != 1:
            raise ValueError(f"y has shape {np.shape(y)}, expected (p,)")
        if not self.models_:
            self.models_ = [SparseGP(**self.kwargs) for _ in range(len(yv))]
        if len(yv) != len(self.models_):
            raise ValueError(f"y has shape {yv.shape}, expected ({len(self.models_)},)")
        return np.array([g.update(x, yk) for g, yk in zip(self.models_, yv, strict=True)])

    @property
    def params_(self) -> list[dict]:
        """Hyperparameters of each output."""
        self._check()
        return [g.params_ for g in self.models_]

    @property
    def active_(self) -> list[np.ndarray]:
        """Active indices of each output."""
        self._check()
        return [g.active_ for g in self.models_]

    def log_marginal_likelihood(self) -> float:
        """Sum over the independent outputs of their objectives."""
        self._check()
        return float(sum(g.log_marginal_likelihood() for g in self.models_))

    def save(self, path) -> None:
        """Write the model to a versioned ``.npz`` file (atomically)."""
        from .io import save_model

        save_model(self, path)

    @classmethod
    def load(cls, path) -> MultiOutputSparseGP:
        """Read a model written by :meth:`save`."""
        from .io import load_model

        model = load_model(path)
        if not isinstance(model, cls):
            raise ValueError(f"{path}: holds a {type(model).__name__}, not a {cls.__name__}")
        return model
