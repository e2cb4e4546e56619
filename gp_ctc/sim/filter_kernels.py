"""Compiled kernels (Numba) for the state estimators' per-step work.

A Kalman update or a fixed-lag smoother's estimate is a few dozen flops over arrays of a few
elements; as NumPy expressions each costs ~2 µs of wrapper per operation, ~12 µs per step for
the Kalman filter (docs/gp-notes.md, round 6). Each function here is one call, compiled at
import (explicit signatures, cached on disk); the Kalman step's only allocation is its (s,)
prediction.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["kalman_step", "savgol_point"]

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@numba.njit("void(f8[:, :], f8[:], f8[:, :], f8[:], f8[:], f8[:])", **_JIT)
def kalman_step(F, gain, x, z, q_out, dq_out):  # pragma: no cover - compiled
    """One predict-and-correct step of independent per-joint filters, in place.

    ``x`` (s, nv) holds each joint's state (a column, s ≥ 2: [q, q̇, ...]); it becomes
    ``x⁺ = F x + gain (z − (F x)₀)``. ``F`` (s, s) is the transition, ``gain`` (s,) the
    steady-state Kalman gain, ``z`` (nv,) the measured positions. ``q_out`` and ``dq_out``
    (nv,) receive the corrected x⁺₀ and x⁺₁."""
    s, nv = x.shape
    pred = np.empty(s)
    for j in range(nv):
        for r in range(s):
            acc = 0.0
            for c in range(s):
                acc += F[r, c] * x[c, j]
            pred[r] = acc
        innovation = z[j] - pred[0]
        for r in range(s):
            x[r, j] = pred[r] + gain[r] * innovation
        q_out[j] = x[0, j]
        dq_out[j] = x[1, j]


@numba.njit("void(f8[:, :], f8[:, :], f8[:, :], i8, f8[:, :])", **_JIT)
def savgol_point(coeffs, q_buf, tau_buf, first, out):  # pragma: no cover - compiled
    """A fixed-lag Savitzky–Golay estimate from the window ``buf[first : first + width]``.

    ``coeffs`` (3, width): the filters for the value, first and second derivative at the
    window's centre. ``q_buf``, ``tau_buf`` (≥ first + width, nv): the measured positions and
    torques. ``out`` (4, nv) receives q, q̇, q̈ (the three filters on the positions) and τ (the
    value filter on the torques)."""
    width = coeffs.shape[1]
    nv = q_buf.shape[1]
    for j in range(nv):
        a0 = a1 = a2 = t0 = 0.0
        for i in range(width):
            qi = q_buf[first + i, j]
            a0 += coeffs[0, i] * qi
            a1 += coeffs[1, i] * qi
            a2 += coeffs[2, i] * qi
            t0 += coeffs[0, i] * tau_buf[first + i, j]
        out[0, j], out[1, j], out[2, j], out[3, j] = a0, a1, a2, t0


def _warm_up() -> None:
    """Call each kernel once: a cached kernel's first call still costs 0.1–0.4 ms."""
    x, one = np.zeros((3, 1)), np.zeros(1)
    kalman_step(np.eye(3), np.zeros(3), x, one, np.empty(1), np.empty(1))
    savgol_point(np.zeros((3, 1)), np.zeros((1, 1)), np.zeros((1, 1)), 0, np.empty((4, 1)))


_warm_up()
