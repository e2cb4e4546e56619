"""Compiled kernels (Numba) of predictions at one input: a posterior's mean and variance from
its inverse rows, and the means of stacked posteriors.

Like :mod:`~gp_ctc.gp.compiled`'s, each replaces a handful of NumPy calls whose wrappers cost
more than their arithmetic at the control loop's sizes (m ≈ 50), and each is compiled when this
module is imported (explicit signatures, cached on disk), so no prediction pays for a
compilation. Arrays may have any memory layout; only :func:`inverse_point` allocates (its
(2m + 1,) product, so that concurrent calls share nothing).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .compiled import _JIT

__all__ = ["inverse_point", "stack_write", "stacked_means"]


@numba.njit("Tuple((f8, f8))(f8[:], f8[:, :], f8[:], f8[:, :], f8)", **_JIT)
def inverse_point(x, Za, inv_ls, PT, signal_var):  # pragma: no cover - compiled
    """Mean and latent variance at ``x`` (d,) of a posterior held as inverse rows.

    With ``e_i = exp(-|Za[i] - x * inv_ls|² / 2)`` for the scaled active inputs ``Za`` (m, d)
    and ``v = PTᵀ e``, ``PT`` (m, 2m + 1) the transposed
    :func:`~gp_ctc.gp.predictor.inverse_rows`: mean ``v[0]``, variance ``signal_var -
    |v[1 : m + 1]|² + |v[m + 1 :]|²`` (eq. 23-24; may round below zero).
    """
    m, d = Za.shape
    rows = PT.shape[1]
    xs = np.empty(d)
    for k in range(d):
        xs[k] = x[k] * inv_ls[k]
    v = np.zeros(rows)
    for i in range(m):
        s = 0.0
        for k in range(d):
            t = Za[i, k] - xs[k]
            s += t * t
        e = math.exp(-0.5 * s)
        for j in range(rows):
            v[j] += PT[i, j] * e
    aa, bb = 0.0, 0.0
    for j in range(1, m + 1):
        aa += v[j] * v[j]
    for j in range(m + 1, rows):
        bb += v[j] * v[j]
    return v[0], signal_var - aa + bb


@numba.njit("void(f8[:, :, :], f8[:, :], f8[:, :], f8[:], f8[:])", **_JIT)
def stacked_means(Z, W, scale, x, out):  # pragma: no cover - compiled
    """``out[j] = sum_i W[j, i] exp(-|Z[j, i] - x * scale[j]|²)`` for stacked posteriors:
    ``Z`` (p, M, d) the active inputs times ``scale`` (p, d), ``W`` (p, M) the weights, ``x``
    (d,); ``out`` (p,)."""
    p, M, d = Z.shape
    for j in range(p):
        acc = 0.0
        for i in range(M):
            w = W[j, i]
            if w == 0.0:
                continue
            s = 0.0
            for k in range(d):
                t = Z[j, i, k] - x[k] * scale[j, k]
                s += t * t
            acc += w * math.exp(-s)
        out[j] = acc


@numba.njit("void(f8[:, :, :], f8[:, :], f8[:, :], i8, f8[:, :], f8[:], f8[:], f8, f8)", **_JIT)
def stack_write(Z, W, scale, j, Xa, inv_ls, alpha, signal_var, far):  # pragma: no cover
    """Write posterior ``j`` into the stacks of :func:`stacked_means`: ``scale[j] = inv_ls /
    sqrt(2)``, ``Z[j, i] = Xa[i] * scale[j]`` and ``W[j, i] = signal_var alpha[i]`` for its m
    active points (``Xa`` (m, d), ``alpha`` (m,)); the rows above m get ``far`` and weight 0."""
    m, d = Xa.shape
    for k in range(d):
        scale[j, k] = inv_ls[k] * math.sqrt(0.5)
    for i in range(Z.shape[1]):
        if i < m:
            for k in range(d):
                Z[j, i, k] = Xa[i, k] * scale[j, k]
            W[j, i] = signal_var * alpha[i]
        else:
            for k in range(d):
                Z[j, i, k] = far
            W[j, i] = 0.0


def _warm_up() -> None:
    """Call every kernel once (a cached kernel's first call still costs 0.1–0.4 ms)."""
    one, vec, mat = np.ones(1), np.ones(1), np.eye(1)
    inverse_point(one, mat, one, np.ones((1, 3)), 1.0)
    Z, W, scale = np.zeros((1, 1, 1)), np.zeros((1, 1)), np.ones((1, 1))
    stack_write(Z, W, scale, 0, mat, one, one, 1.0, 1e100)
    stacked_means(Z, W, scale, one, vec)


_warm_up()
