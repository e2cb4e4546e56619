"""Single-point prediction of one posterior or a stack of posteriors sharing the input."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from ..errors import InputError
from .compiled_point import inverse_point
from .posterior import Posterior

__all__ = ["SOLVE_CALLS", "PointPredictor", "inverse_rows"]

SOLVE_CALLS = 5
"""Calls a solve-mode :class:`PointPredictor` serves before it builds the triangular inverses."""

_FAR = 1e100  # padding input: its kernel value exp(-huge) is exactly zero


def inverse_rows(post: Posterior) -> np.ndarray:
    """``signal_var * [alpha^T; L^-1; noise_std L_A^-1]``, shape (2m + 1, m), for m active points.

    Times the scaled kernel column ``e = k_I(x) / signal_var`` it gives the mean (row 0) and the
    two vectors whose squared norms are the variance terms of eq. 24.
    """
    m = len(post.alpha)
    P = np.empty((2 * m + 1, m))
    if m:
        P[0] = post.alpha
        P[1 : m + 1] = lapack.dtrtri(post.L, lower=1)[0]
        P[m + 1 :] = math.sqrt(post.noise_var) * lapack.dtrtri(post.LA, lower=1)[0]
    P *= post.signal_var
    return P


class _Point:
    """One posterior's single-point evaluation: two triangular solves, or its inverse rows
    (one compiled call, :func:`~gp_ctc.gp.compiled_point.inverse_point`)."""

    def __init__(self, post: Posterior) -> None:
        self.post, self.m = post, len(post.alpha)
        self.inv_ls = 1.0 / post.lengthscales  # (d,)
        self.Za = post.Xa * self.inv_ls  # (m, d) active inputs divided by the lengthscales
        self.LT, self.LAT = post.L.T, post.LA.T  # Fortran-ordered views for dtrtrs
        self.PT: np.ndarray | None = None  # (m, 2m + 1) inverse rows, transposed, once built

    def invert(self) -> None:
        """Build the inverse rows (O(m^3) once; each evaluation then O(m^2))."""
        self.PT = np.ascontiguousarray(inverse_rows(self.post).T)

    def __call__(self, x: np.ndarray) -> tuple[float, float]:
        """Mean and latent std at ``x`` (d,) (eq. 23-24)."""
        post, m = self.post, self.m
        if m == 0:
            return 0.0, math.sqrt(post.signal_var)
        if self.PT is not None:
            mean, var = inverse_point(x, self.Za, self.inv_ls, self.PT, post.signal_var)
        else:
            diff = self.Za - x * self.inv_ls
            k = post.signal_var * np.exp(-0.5 * np.einsum("ij,ij->i", diff, diff))
            a = lapack.dtrtrs(self.LT, k, lower=0, trans=1)[0]
            b = lapack.dtrtrs(self.LAT, k, lower=0, trans=1)[0]
            mean, var = float(k @ post.alpha), post.signal_var - a @ a + post.noise_var * (b @ b)
        return mean, math.sqrt(var) if var > 0.0 else 0.0


class _Stack(NamedTuple):
    """Inverse rows of p posteriors stacked and padded to the largest active-set size M."""

    Za: np.ndarray  # (p, M, d) scaled active inputs, padded with far-away points
    inv_ls: np.ndarray  # (p, 1, d)
    P: np.ndarray  # (p, 2M + 1, M) inverse rows, zero-padded
    signal_var: np.ndarray  # (p,)
    M: int


def _stacked(points: list[_Point]) -> _Stack:
    """Stack the inverse rows of ``points`` (built here if missing)."""
    p, d = len(points), points[0].Za.shape[1]
    M = max(1, max(pt.m for pt in points))
    Za, P = np.full((p, M, d), _FAR), np.zeros((p, 2 * M + 1, M))
    for j, pt in enumerate(points):
        m, rows = pt.m, inverse_rows(pt.post) if pt.PT is None else pt.PT.T
        Za[j, :m] = pt.Za
        P[j, 0, :m] = rows[0]
        P[j, 1 : m + 1, :m] = rows[1 : m + 1]
        P[j, M + 1 : M + 1 + m, :m] = rows[m + 1 :]
    inv_ls = np.stack([pt.inv_ls for pt in points])[:, None, :]
    return _Stack(Za, inv_ls, P, np.array([pt.post.signal_var for pt in points]), M)


class PointPredictor:
    """Mean and latent std (noise excluded) of p posteriors with one input size d, at one input.

    Inverse mode precomputes :func:`inverse_rows` of each posterior, so a prediction is one
    kernel column and one matrix-vector product. With p > 1 the posteriors are stacked into
    (p, M, d) and (p, 2M + 1, M) arrays (M the largest active-set size; smaller sets are padded
    with far-away points whose weights are zero), so the cost barely grows with p. Solve mode
    is cheap to build (for posteriors that change every few calls, as online) and uses two
    LAPACK triangular solves per posterior; after :data:`SOLVE_CALLS` calls each posterior gets
    its inverse rows (evaluated one by one, not restacked). Both agree with
    :func:`~gp_ctc.gp.posterior.predict_posterior` to rounding error on well-conditioned
    problems. A predictor is a snapshot: build a new one when a posterior changes.

    Args:
        posteriors: One or more posteriors with the same input size d (any of them may have no
            active points: it predicts its prior, mean 0 and std sqrt(signal_var)).
        inverses: Start in inverse mode (else solve mode).

    Raises:
        InputError: If there are no posteriors or their input sizes differ.
    """

    def __init__(self, posteriors: Sequence[Posterior], inverses: bool = True) -> None:
        posts = list(posteriors)
        dims = {post.Xa.shape[1] for post in posts}
        if not posts or len(dims) != 1:
            raise InputError("PointPredictor needs posteriors of one input size, got active "
                             f"inputs of shapes {[post.Xa.shape for post in posts]}")
        self.p, self.d = len(posts), dims.pop()
        self._points = [_Point(post) for post in posts]
        self._stack: _Stack | None = None
        self._solves = 0 if inverses else SOLVE_CALLS  # solve-mode calls left
        if inverses:
            if self.p == 1:
                self._points[0].invert()
            else:
                self._stack = _stacked(self._points)

    @property
    def inverses(self) -> bool:
        """Whether the predictor is in inverse mode."""
        return self._stack is not None or self._points[0].PT is not None

    def _count(self) -> None:
        """Count a call: the first one after the solve-mode calls builds the inverses."""
        if self._solves:
            self._solves -= 1
        elif self._stack is None and self._points[0].PT is None:
            for pt in self._points:
                pt.invert()

    def predict_single(self, x: np.ndarray) -> tuple[float, float]:
        """Mean and latent std of the only posterior (p = 1) at ``x`` of shape (d,) (unchecked)."""
        if self.p != 1:
            raise InputError(f"predict_single needs one posterior, this predictor has {self.p}")
        self._count()
        return self._points[0](x)

    def predict(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and latent stds, each of shape (p,), at ``x`` of shape (d,) (unchecked)."""
        s = self._stack
        if s is None:
            self._count()
            pairs = [pt(x) for pt in self._points]
            return np.array([mean for mean, _ in pairs]), np.array([std for _, std in pairs])
        diff = s.Za - x * s.inv_ls
        e = np.exp(-0.5 * np.einsum("pij,pij->pi", diff, diff))
        v = np.matmul(s.P, e[:, :, None])[..., 0]  # (p, 2M + 1): BLAS, unlike einsum
        a, b = v[:, 1 : s.M + 1], v[:, s.M + 1 :]
        var = s.signal_var - np.einsum("pi,pi->p", a, a) + np.einsum("pi,pi->p", b, b)
        return v[:, 0], np.sqrt(np.maximum(var, 0.0))
